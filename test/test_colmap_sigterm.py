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
print('ready', flush=True)
try:
    rclpy.spin(node)
except BaseException as exc:
    print('spin ended:', type(exc).__name__, flush=True)
"""


def _run_then_term(args, env, timeout=60.0):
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
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, out, err


@pytest.mark.parametrize('order', ['before', 'after'])
def test_an_rclpy_node_that_imports_pycolmap_shuts_down_cleanly_on_sigterm(ros_domain, order):
    """
    With pycolmap imported before or after rclpy.init, SIGTERM ends the spin, exit 0.

    A plain ``import pycolmap`` makes the same node print glog's "SIGTERM received"
    stack trace and exit 143.
    """
    code, out, err = _run_then_term([NODE, order], ros_env(ros_domain))
    assert 'spin ended: ExternalShutdownException' in out, (out, err)
    assert code == 0, (out, err)
    assert 'SIGTERM' not in err and 'stack trace' not in err, err


def test_a_plain_process_still_dies_on_sigterm_without_a_stack_trace():
    """No handler of its own: the default action (terminated by SIGTERM), no glog trace."""
    code, out, err = _run_then_term(
        ['from unav_ros.colmap import pycolmap\nimport time\nprint("ready", flush=True)\n'
         'time.sleep(60)'], None)
    assert code == -signal.SIGTERM
    assert 'stack trace' not in err, err
