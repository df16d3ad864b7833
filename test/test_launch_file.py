"""
config/backpack.launch.py, checked without launch or launch_ros (not installable here).

The file is parsed with :mod:`ast`: it compiles, defines
``generate_launch_description``, starts exactly setup.py's node entry points, uses
only declared launch arguments, and gives every node the installed backpack.yaml,
the namespace and (for the nodes that declare it) ``map_dir``. It is also linted
here, as test_lint covers only the package, the tests and setup.py.
"""

import ast
import os
from pathlib import Path
import re

from ament_flake8.main import main_with_errors as flake8_main
from ament_pep257.main import main as pep257_main
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
LAUNCH = ROOT / 'config' / 'backpack.launch.py'
INSTALLED = ROOT / 'install' / 'unav_ros' / 'share' / 'unav_ros'


def _function() -> ast.FunctionDef:
    tree = ast.parse(LAUNCH.read_text(), str(LAUNCH))
    found = [n for n in tree.body
             if isinstance(n, ast.FunctionDef) and n.name == 'generate_launch_description']
    assert len(found) == 1, 'no top-level generate_launch_description()'
    return found[0]


def _calls(name: str) -> list:
    """Return the calls of ``name`` (``Node`` or ``x.Node``) in generate_launch_description."""
    def called(node):
        f = node.func
        return f.id if isinstance(f, ast.Name) else getattr(f, 'attr', None)
    return [n for n in ast.walk(_function()) if isinstance(n, ast.Call) and called(n) == name]


def _resolve(node: ast.AST) -> ast.AST:
    """Follow a local name to the value it was assigned in generate_launch_description."""
    assigned = {t.id: a.value for a in ast.walk(_function()) if isinstance(a, ast.Assign)
                for t in a.targets if isinstance(t, ast.Name)}
    while isinstance(node, ast.Name) and node.id in assigned:
        node = assigned[node.id]
    return node


def _keyword(call: ast.Call, name: str, position: int = None):
    for k in call.keywords:
        if k.arg == name:
            return k.value
    if position is not None and len(call.args) > position:
        return call.args[position]
    return None


def _launch_configuration(node: ast.AST):
    """Return the argument name if ``node`` is (a name bound to) LaunchConfiguration('x')."""
    node = _resolve(node)
    if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'LaunchConfiguration':
        return ast.literal_eval(_keyword(node, 'variable_name', 0))
    return None


def _declared() -> dict:
    """Return ``{name: DeclareLaunchArgument call}``."""
    return {ast.literal_eval(_keyword(c, 'name', 0)): c for c in _calls('DeclareLaunchArgument')}


def _node_entry_points() -> set:
    """Return the console_scripts of setup.py that run ``unav_ros.nodes.*``."""
    text = (ROOT / 'setup.py').read_text()
    return set(re.findall(r"'(\w+) = unav_ros\.nodes\.\w+:main'", text))


def test_compiles_and_defines_generate_launch_description():
    compile(LAUNCH.read_text(), str(LAUNCH), 'exec')  # no __pycache__ in config/ (colcon glob)
    function = _function()
    assert not function.args.args, 'ros2 launch calls generate_launch_description()'
    imports = {(n.module, a.name) for n in ast.walk(ast.parse(LAUNCH.read_text()))
               if isinstance(n, ast.ImportFrom) for a in n.names}
    assert {('launch', 'LaunchDescription'), ('launch.actions', 'DeclareLaunchArgument'),
            ('launch.substitutions', 'LaunchConfiguration'),
            ('launch_ros.actions', 'Node')} <= imports
    assert len(_calls('LaunchDescription')) == 1


def test_nodes_are_exactly_the_setup_py_node_entry_points():
    nodes = _calls('Node')
    executables = sorted(ast.literal_eval(_keyword(n, 'executable')) for n in nodes)
    assert len(_node_entry_points()) == 5
    assert executables == sorted(_node_entry_points())
    assert {ast.literal_eval(_keyword(n, 'package')) for n in nodes} == {'unav_ros'}


def test_every_launch_configuration_is_declared_and_used():
    used = {_launch_configuration(c) for c in _calls('LaunchConfiguration')}
    declared = _declared()
    assert used <= set(declared), f'not declared: {sorted(used - set(declared))}'
    assert set(declared) == {'namespace', 'map_dir', 'params_file'} == used
    for name, call in declared.items():
        assert _keyword(call, 'description') is not None, f'{name} has no description'


def test_params_file_default_is_the_installed_backpack_yaml():
    default = _resolve(_keyword(_declared()['params_file'], 'default_value', 1))
    shares = [c for c in ast.walk(default) if isinstance(c, ast.Call)
              and getattr(c.func, 'id', None) == 'get_package_share_directory']
    assert [ast.literal_eval(c.args[0]) for c in shares] == ['unav_ros']
    path = eval(compile(ast.Expression(default), str(LAUNCH), 'eval'),
                {'os': os, 'get_package_share_directory': lambda package: '/share/' + package})
    assert Path(path) == Path('/share/unav_ros/config/backpack.yaml')
    if not INSTALLED.is_dir():
        pytest.skip('no install tree (colcon build) to find the installed files in')
    assert (INSTALLED / 'config' / 'backpack.yaml').is_file()
    assert (INSTALLED / 'config' / 'backpack.launch.py').is_file(), 'rebuild with colcon'


def test_every_node_gets_params_file_namespace_and_its_map_dir():
    map_dir_default = ast.literal_eval(_keyword(_declared()['map_dir'], 'default_value', 1))
    sections = yaml.safe_load((ROOT / 'config' / 'backpack.yaml').read_text())
    for node in _calls('Node'):
        exe = ast.literal_eval(_keyword(node, 'executable'))
        assert _launch_configuration(_keyword(node, 'namespace')) == 'namespace', exe
        parameters = _resolve(_keyword(node, 'parameters'))
        assert isinstance(parameters, ast.List), exe
        first, *rest = parameters.elts
        assert _launch_configuration(first) == 'params_file', f'{exe}: the file comes first'
        overrides = {}
        for item in rest:
            item = _resolve(item)
            assert isinstance(item, ast.Dict), exe
            for key, value in zip(item.keys, item.values):
                overrides[ast.literal_eval(key)] = _launch_configuration(value)
        source = (ROOT / 'unav_ros' / 'nodes' / f'{exe}.py').read_text()
        takes_map = re.search(r"declare\(self,\s*'map_dir'", source) is not None
        assert overrides == ({'map_dir': 'map_dir'} if takes_map else {}), exe
        if takes_map:  # the argument's default is the file's value
            assert sections[f'/**/{exe}']['ros__parameters']['map_dir'] == map_dir_default


@pytest.mark.linter
def test_launch_file_lint():
    rc, errors = flake8_main(argv=[str(LAUNCH)])
    assert rc == 0, f'{len(errors)} flake8 errors:\n' + '\n'.join(errors)
    assert pep257_main(argv=[str(LAUNCH)]) == 0, 'pep257 errors (see output above)'
