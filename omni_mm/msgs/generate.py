# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Generate the published JSON Schemas of the payloads from their structs.

``python -m omni_mm.msgs.generate --write`` rewrites ``msg_schemas/<kind>.schema.json`` of every
payload kind; ``--check`` exits 1 naming the files that differ (a test runs the same
comparison). ``scenario`` and ``mission_report`` are files, not topics: their schemas are
written by hand and not touched here.
"""

import argparse
import json
from pathlib import Path
import sys
from typing import List, Optional

from omni_mm.msgs.base import kinds, schema


def text(kind: str) -> str:
    """Return the file text of the schema of ``kind`` (sorted keys, two-space indent)."""
    return json.dumps(schema(kind), indent=2, sort_keys=True, ensure_ascii=False) + '\n'


def differing(folder: Path) -> List[str]:
    """Return the kinds whose schema file in ``folder`` is missing or differs."""
    out = []
    for kind in sorted(kinds()):
        file = folder / f'{kind}.schema.json'
        if not file.is_file() or file.read_text(encoding='utf-8') != text(kind):
            out.append(kind)
    return out


def write(folder: Path) -> List[Path]:
    """Write the schema file of every payload kind into ``folder``; return the paths."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for kind in sorted(kinds()):
        path = folder / f'{kind}.schema.json'
        path.write_text(text(kind), encoding='utf-8')
        paths.append(path)
    return paths


def main(argv: Optional[List[str]] = None) -> int:
    """Write or check the generated schemas (default folder: the checkout's msg_schemas)."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--folder', type=Path,
                        default=Path(__file__).resolve().parents[2] / 'msg_schemas')
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument('--write', action='store_true', help='rewrite the schema files')
    mode.add_argument('--check', action='store_true', help='exit 1 when a file differs')
    opts = parser.parse_args(argv)
    if opts.write:
        for path in write(opts.folder):
            print(path)
        return 0
    stale = differing(opts.folder)
    for kind in stale:
        print(f'{kind}.schema.json differs from its struct', file=sys.stderr)
    return 1 if stale else 0


if __name__ == '__main__':
    sys.exit(main())
