# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Locate the package's installed data: ``share/omni_mm`` with ``config/`` and ``msg_schemas/``.

The ament index is asked first (``AMENT_PREFIX_PATH``, as in a sourced workspace); then the
running environment's prefix (a pip install into a virtual environment that was not activated);
then the source tree (running from a checkout). The first that holds ``package.xml`` wins.
"""

from pathlib import Path
import sys
from typing import List

PACKAGE = 'omni_mm'


def _candidates() -> List[Path]:
    found = []
    try:
        from ament_index_python.packages import get_package_share_directory
        found.append(Path(get_package_share_directory(PACKAGE)))
    except (ImportError, LookupError, OSError, ValueError):
        pass
    found.append(Path(sys.prefix) / 'share' / PACKAGE)
    found.append(Path(__file__).resolve().parent.parent)
    return found


def share_dir() -> Path:
    """
    Return the directory holding ``package.xml``, ``config/`` and ``msg_schemas/``.

    :raises FileNotFoundError: when no installed or source copy can be found.
    """
    for candidate in _candidates():
        if (candidate / 'package.xml').is_file() and (candidate / 'config').is_dir():
            return candidate
    raise FileNotFoundError(
        f'cannot find share/{PACKAGE}: run scripts/setup.sh or source your workspace')


def config_path(*parts: str) -> Path:
    """Return a path under the installed ``config/`` directory (not checked for existence)."""
    return share_dir().joinpath('config', *parts)


def schema_dir() -> Path:
    """Return the installed ``msg_schemas/`` directory."""
    return share_dir() / 'msg_schemas'
