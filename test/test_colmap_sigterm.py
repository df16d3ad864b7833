"""SIGTERM stays the process's own after pycolmap is imported (unav_ros.colmap)."""

import signal
import subprocess
import sys
import time

import pytest

from ros_harness import ros_env

NODE = """
import sys
import rclpy
from rclpy.node import Node
if sys.argv[1] == 'before':
    from unav_ros.colmap import pycolmap
rclpy.init()
if sys.argv[1] == 'after':
    from unav_ros.colmap import pycolmap
node = Node('sigterm_probe')
assert pycolmap.Camera  # the real module
# 'ready' comes from inside the spin: a SIGTERM sent before it would find no spin to end
timer = node.create_timer(0.2, lambda: (print('ready', flush=True), timer.cancel()))
try:
    rclpy.spin(node)
except BaseException as exc:
    print('spin ended:', type(exc).__name__, flush=True)
"""


def _run_then_term(args, env, timeout=60.0, wait=30.0):
    proc = subprocess.Popen([sys.executable, '-c', *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + timeout
        line = ''
        while 'ready' not in line and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line and proc.poll() is not None:
                break
        assert 'ready' in line, proc.stderr.read()
        time.sleep(0.5)           # the node idle in its spin, as a running node is
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=wait)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, out, err


HANDLER = """
import ctypes, signal, sys
import rclpy
libc = ctypes.CDLL(None)


def action():
    buf = ctypes.create_string_buffer(1024)
    assert libc.sigaction(int(signal.SIGTERM), None, buf) == 0
    return buf.raw[:ctypes.sizeof(ctypes.c_void_p)]   # sa_handler, the first field


rclpy.init()            # rclpy's SIGTERM handler
before = action()
if sys.argv[1] == 'plain':
    import pycolmap
else:
    from unav_ros.colmap import pycolmap
assert pycolmap.Camera
print('same' if action() == before else 'changed', flush=True)
"""


@pytest.mark.parametrize('how, expected', [('unav', 'same'), ('plain', 'changed')])
def test_importing_pycolmap_leaves_the_sigterm_action_of_rclpy_in_place(how, expected):
    """The C-level SIGTERM handler is rclpy's after the import; a plain import replaces it."""
    out = subprocess.run([sys.executable, '-c', HANDLER, how], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == expected, (out.stdout, out.stderr)


@pytest.mark.parametrize('order', ['before', 'after'])
def test_an_rclpy_node_that_imports_pycolmap_shuts_down_cleanly_on_sigterm(ros_domain, order):
    """
    With pycolmap imported before or after rclpy.init, SIGTERM ends the spin, exit 0.

    A plain ``import pycolmap`` makes the same node print glog's "SIGTERM received"
    stack trace and exit 143, every time. rclpy itself (no pycolmap at all) now and
    then misses a SIGTERM on a loaded machine and spins on (2 of 25 runs with both
    cores busy), so a run that does not end is tried again, up to three times; a run
    that prints glog's trace or exits non-zero fails at once.
    """
    for attempt in range(3):
        try:
            code, out, err = _run_then_term([NODE, order], ros_env(ros_domain), wait=10.0)
        except subprocess.TimeoutExpired:
            continue
        assert 'SIGTERM' not in err and 'stack trace' not in err, err
        assert code == 0, (out, err)
        assert 'spin ended: ' in out, (out, err)
        return
    pytest.fail('the node never ended its spin on SIGTERM (3 tries)')


def test_a_plain_process_still_dies_on_sigterm_without_a_stack_trace():
    """No handler of its own: the default action (terminated by SIGTERM), no glog trace."""
    code, out, err = _run_then_term(
        ['from unav_ros.colmap import pycolmap\nimport time\nprint("ready", flush=True)\n'
         'time.sleep(60)'], None)
    assert code == -signal.SIGTERM
    assert 'stack trace' not in err, err
