# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Lint the whole project with ament's settings (flake8, pep257) and check licence headers."""

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PYTHON_TREES = ['omni_mm', 'test', 'bench', 'scripts', 'setup.py']
HEADER = '# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.'


def _paths():
    return [str(ROOT / p) for p in PYTHON_TREES if (ROOT / p).exists()]


def _sources(suffixes=('.py',)):
    for tree in PYTHON_TREES:
        path = ROOT / tree
        files = [path] if path.is_file() else sorted(path.rglob('*'))
        for file in files:
            if file.suffix in suffixes and '__pycache__' not in file.parts:
                yield file


@pytest.mark.linter
def test_flake8():
    from ament_flake8.main import main_with_errors
    cwd = os.getcwd()
    os.chdir(ROOT)
    try:
        rc, errors = main_with_errors(argv=_paths())
    finally:
        os.chdir(cwd)
    assert rc == 0, f'flake8 found {len(errors)} problem(s):\n' + '\n'.join(map(str, errors))


@pytest.mark.linter
def test_pep257():
    from ament_pep257.main import main
    rc = main(argv=_paths())
    assert rc == 0, 'pep257 found problems (see captured output)'


@pytest.mark.linter
def test_copyright_headers():
    missing = []
    for file in list(_sources(('.py', '.sh'))) + [ROOT / '.ci' / 'run']:
        lines = file.read_text(encoding='utf-8').splitlines()[:3]
        if HEADER not in lines:
            missing.append(str(file.relative_to(ROOT)))
    assert not missing, f'files without the licence header line {HEADER!r}: {missing}'
