# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Build script of the omni_mm ament_python package (colcon and pip alike)."""

from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = 'omni_mm'
HERE = Path(__file__).resolve().parent

# `ros2 run omni_mm <name>` executables: name -> module:function.
EXECUTABLES = {
    'simulator': 'omni_mm.nodes.simulator_node:main',
    'perception': 'omni_mm.nodes.perception_node:main',
    'action_selection': 'omni_mm.nodes.action_selection_node:main',
    'impedance_control': 'omni_mm.nodes.impedance_control_node:main',
    'watchdog': 'omni_mm.nodes.watchdog_node:main',
    'negotiation': 'omni_mm.nodes.negotiation_node:main',
    'agent': 'omni_mm.nodes.agent:main',
    'mission': 'omni_mm.nodes.mission:main',
}


def _tree(folder: str) -> list:
    """Return data_files entries installing ``folder`` under share/omni_mm, keeping its tree."""
    entries = {}
    for path in sorted((HERE / folder).rglob('*')):
        if path.is_file() and '__pycache__' not in path.parts:
            rel = path.relative_to(HERE)
            entries.setdefault(str(Path('share', PACKAGE, rel.parent)), []).append(str(rel))
    return sorted(entries.items())


setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench', 'bench.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        *_tree('config'),
        *_tree('msg_schemas'),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='omni_mm maintainers',
    maintainer_email='omni-mm-maintainers@example.org',
    description='Cooperative omnidirectional mobile manipulators with impedance control (ROS 2).',
    license='Apache-2.0',
    python_requires='>=3.10',
    extras_require={'test': ['pytest']},
    entry_points={
        'console_scripts': [f'{name} = {target}' for name, target in EXECUTABLES.items()],
    },
)
