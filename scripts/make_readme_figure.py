#!/usr/bin/env python3
# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Regenerate the README's picture: run the default mission and draw it.

usage: ``.venv/bin/python scripts/make_readme_figure.py [--scenario NAME] [--out FILE.png]``

Runs ``mission --scenario carry_bar_2robots --plot docs/figures/mission_default.png --report
docs/figures/mission_default.json`` (as fast as possible, on ``$ROS_DOMAIN_ID``) and exits with
the mission's exit code, so a failed mission is noticed before its picture is committed.
"""

import argparse
import os
from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    """Run the default mission with ``--plot``; return the mission's exit code."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--scenario', default='carry_bar_2robots')
    parser.add_argument('--out', type=Path, default=ROOT / 'docs' / 'figures' /
                        'mission_default.png')
    args = parser.parse_args()
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    from omni_mm.nodes import mission
    args.out.parent.mkdir(parents=True, exist_ok=True)
    rc = mission.main(['--scenario', args.scenario, '--plot', str(args.out),
                       '--report', str(args.out.with_suffix('.json'))])
    if rc != 0:
        print(f'error: the mission did not succeed (exit code {rc}); '
              f'do not commit {args.out}', file=sys.stderr)
    return rc


if __name__ == '__main__':
    sys.exit(main())
