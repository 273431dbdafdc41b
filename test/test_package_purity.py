# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Guard the architecture: the computing core never imports ROS, and never logs."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / 'omni_mm'
CORE = ['models', 'control', 'world', 'agent', 'mission', 'msgs', 'params.py']
ROS_MODULES = ('rclpy', 'rosidl_runtime_py', 'rosgraph_msgs', 'builtin_interfaces', 'std_srvs',
               'rcl_interfaces', 'launch', 'launch_ros')


def _core_files():
    for entry in CORE:
        path = PACKAGE / entry
        if path.is_file():
            yield path
        elif path.is_dir():
            yield from sorted(path.rglob('*.py'))


def _imports(file: Path):
    tree = ast.parse(file.read_text(encoding='utf-8'), filename=str(file))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.lineno, node.module


def _is_ros(module: str) -> bool:
    top = module.split('.')[0]
    return top in ROS_MODULES or top.endswith('_msgs') or top.endswith('_srvs')


@pytest.mark.parametrize('file', list(_core_files()), ids=lambda f: str(f.relative_to(PACKAGE)))
def test_core_module_imports_no_ros_and_does_not_log(file):
    bad = [f'{file.name}:{line}: imports {mod}' for line, mod in _imports(file)
           if _is_ros(mod) or mod.split('.')[0] == 'logging']
    assert not bad, 'the pure core must not import ROS or log:\n' + '\n'.join(bad)


def test_the_guard_catches_a_ros_import(tmp_path):
    probe = tmp_path / 'probe.py'
    probe.write_text('import numpy\nfrom geometry_msgs.msg import Twist\nimport rclpy.node\n')
    found = [mod for _, mod in _imports(probe) if _is_ros(mod)]
    assert found == ['geometry_msgs.msg', 'rclpy.node']


#: the core's packages, imported one by one in a process where ROS cannot be imported
TRANSITIVE_CORE = ['models', 'control', 'world', 'agent', 'mission', 'msgs']

_BLOCKED_IMPORT = """
import importlib, importlib.abc, sys
ROS = {ros!r}


class BlockRos(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        top = name.split('.')[0]
        if top in ROS or top.endswith('_msgs') or top.endswith('_srvs') or \\
                name.startswith('omni_mm.nodes'):
            raise ImportError(f'blocked: {{name}}')
        return None


sys.meta_path.insert(0, BlockRos())
failed = []
for module in sys.argv[1:]:
    try:
        importlib.import_module(module)
    except ImportError as error:
        failed.append(f'{{module}}: {{error}}')
print('\\n'.join(failed))
sys.exit(1 if failed else 0)
"""


def _core_modules():
    for entry in TRANSITIVE_CORE + ['params.py']:
        path = PACKAGE / entry
        files = [path] if path.is_file() else sorted(path.rglob('*.py'))
        for file in files:
            parts = file.relative_to(PACKAGE.parent).with_suffix('').parts
            yield '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def _import_blocked(modules, path=None):
    import os
    import subprocess
    import sys
    env = dict(os.environ)
    if path is not None:
        env['PYTHONPATH'] = os.pathsep.join([str(path), env.get('PYTHONPATH', '')])
    script = _BLOCKED_IMPORT.format(ros=ROS_MODULES)
    return subprocess.run([sys.executable, '-c', script, *modules], capture_output=True,
                          text=True, timeout=120, cwd=PACKAGE.parent, env=env)


def test_core_modules_import_with_ros_blocked():
    """Every core module imports where rclpy and the nodes cannot: it is pure transitively."""
    modules = list(_core_modules())
    assert len(modules) > 40 and 'omni_mm.agent.behaviour' in modules
    result = _import_blocked(modules)
    assert result.returncode == 0, ('core modules that pull in ROS or omni_mm.nodes:\n'
                                    + result.stdout + result.stderr[-2000:])


def test_the_transitive_guard_catches_an_indirect_ros_import(tmp_path):
    """A module that reaches rclpy or the nodes only through another module is caught."""
    (tmp_path / 'probe_outer.py').write_text('import numpy\nimport probe_inner\n')
    (tmp_path / 'probe_inner.py').write_text('import rclpy.node\n')
    result = _import_blocked(['probe_outer', 'omni_mm.nodes.conversions', 'omni_mm.models.arm'],
                             path=tmp_path)
    assert result.returncode == 1
    assert result.stdout.splitlines() == ['probe_outer: blocked: rclpy',
                                          'omni_mm.nodes.conversions: blocked: omni_mm.nodes']
