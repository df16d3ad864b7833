"""
backpack.yaml reaches its nodes in any namespace (keys ``/**/<node>``).

A real camera_node (it needs no map or model) is started as ``ros2 run`` would,
with ``-r __ns:=...`` and ``--params-file config/backpack.yaml``; another process
reads its parameters back through the node's ``get_parameters`` service. The
in-process check covers every section of the file in several namespaces and shows
why the wildcard is needed: a bare ``camera_node:`` key misses a namespaced node.
"""

from pathlib import Path

import pytest
from rcl_interfaces.srv import GetParameters
import rclpy
from rclpy.parameter import parameter_value_to_python
from ros_harness import start_node
import yaml

ROOT = Path(__file__).resolve().parents[1]
BACKPACK = ROOT / 'config' / 'backpack.yaml'


def _section(node: str) -> dict:
    return yaml.safe_load(BACKPACK.read_text())[f'/**/{node}']['ros__parameters']


def _get_parameters(client, service: str, names: list) -> dict:
    """Read ``names`` through ``service`` (rcl_interfaces/GetParameters) from the client."""
    cli = client.node.create_client(GetParameters, service)
    try:
        assert cli.wait_for_service(timeout_sec=20.0), f'{service} never appeared'
        future = cli.call_async(GetParameters.Request(names=names))
        assert client.wait_for(future.done, 10.0), f'{service} did not answer'
        return dict(zip(names, (parameter_value_to_python(v) for v in future.result().values)))
    finally:
        client.node.destroy_client(cli)


@pytest.mark.parametrize('namespace', ['/backpack', None], ids=['namespaced', 'root'])
def test_camera_node_gets_backpack_yaml_through_its_parameter_service(
        namespace, ros_domain, ros_client, tmp_path):
    expected = _section('camera_node')
    # no real camera is opened: the device is overridden after the params file
    remaps = {'__ns': namespace} if namespace else {}
    with start_node('camera_node', ros_domain, tmp_path, params_file=str(BACKPACK),
                    params={'device': '/dev/video77'}, remaps=remaps) as node:
        service = f'{namespace or ""}/camera_node/get_parameters'
        got = _get_parameters(ros_client, service, sorted(expected))
        assert node.returncode is None, node.output()
    expected['device'] = '/dev/video77'
    assert got == expected
    # the file's values differ from the node's defaults (fps 0.0, publish_rate 0.0),
    # so equality means the file was applied
    assert (got['fps'], got['publish_rate']) == (30.0, 10.0)


def _overrides(context, node: str, namespace: str, *params_files: Path) -> dict:
    """Return the parameters rclpy gives ``namespace``/``node`` from ``params_files``."""
    args = ['--ros-args']
    for path in params_files:
        args += ['--params-file', str(path)]
    found = []
    for cli_args in ([], args):
        n = rclpy.create_node(node, namespace=namespace, context=context, cli_args=cli_args,
                              use_global_arguments=False,
                              automatically_declare_parameters_from_overrides=True)
        found.append({name: p.value for name, p in n.get_parameters_by_prefix('').items()})
        n.destroy_node()
    builtin, params = found  # rclpy's own (use_sim_time, ...), then with the files
    return {name: value for name, value in params.items() if name not in builtin}


@pytest.fixture
def context(ros_domain):
    """Give the test an initialized rclpy context of its own on its private domain."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    yield context
    rclpy.try_shutdown(context=context)


def test_every_section_matches_its_node_in_any_namespace(context, tmp_path):
    sections = yaml.safe_load(BACKPACK.read_text())
    for key, section in sections.items():
        node = key.rsplit('/', 1)[-1]
        for namespace in ('/', '/backpack', '/unav/backpack'):
            got = _overrides(context, node, namespace, BACKPACK)
            assert got == section['ros__parameters'], f'{namespace} {node}'
    # the old bare key reaches only the root namespace
    bare = tmp_path / 'bare.yaml'
    bare.write_text(yaml.safe_dump({'camera_node': sections['/**/camera_node']}))
    camera = sections['/**/camera_node']['ros__parameters']
    assert _overrides(context, 'camera_node', '/', bare) == camera
    assert _overrides(context, 'camera_node', '/backpack', bare) == {}


def test_launch_map_dir_overrides_the_files(context, tmp_path):
    # backpack.launch.py's {'map_dir': ...}: launch_ros writes it to a later params file
    # with the key /** (no node name is given); rclpy applies the files in order
    later = tmp_path / 'launch_params.yaml'
    later.write_text(yaml.safe_dump({'/**': {'ros__parameters': {'map_dir': '/maps/lab'}}}))
    expected = {**_section('localizer_node'), 'map_dir': '/maps/lab'}
    assert _overrides(context, 'localizer_node', '/backpack', BACKPACK, later) == expected
