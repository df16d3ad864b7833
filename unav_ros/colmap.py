"""
pycolmap, imported so that it does not take over SIGTERM.

Importing pycolmap installs glog's failure signal handler, SIGTERM included. After
that, a process told to stop (``kill``, or ``ros2 launch`` escalating after SIGINT)
prints a C stack trace and dies with status 143. Without pycolmap the process would
shut down its own way: an rclpy node ends its spin with ``ExternalShutdownException``
and exits 0. A map build killed during feature extraction (inside OpenMP) printed
the trace and then hung until SIGKILL. Every module takes pycolmap from here: the
first import saves the process's SIGTERM action at the C level (rclpy's handler, or
the default) and puts it back afterwards, whether rclpy was initialised before or
not. The crash signals (SIGSEGV, SIGABRT, ...) keep glog's stack traces.
"""

import ctypes
import signal


def _import_keeping_sigterm():
    libc = ctypes.CDLL(None, use_errno=True)
    saved = ctypes.create_string_buffer(1024)    # a struct sigaction, whatever its layout
    have = libc.sigaction(int(signal.SIGTERM), None, saved) == 0
    import pycolmap as module
    if have:
        libc.sigaction(int(signal.SIGTERM), saved, None)
    return module


pycolmap = _import_keeping_sigterm()
