# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Guard the architecture: the computing core never imports ROS, and never logs."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / 'omni_mm'
CORE = ['models', 'control', 'world', 'agent', 'mission', 'io', 'params.py']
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
