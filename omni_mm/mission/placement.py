# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
How well each robot kept its platform's place in a mission recording.

``python -m omni_mm.mission.placement RECORDING.mcap [--over 0.12]`` reads every robot's
``/<robot>/perception`` (pose and end effector) and ``/<robot>/reference`` (``base_offset``:
where the controller was asked to keep the platform relative to the end effector) and prints,
per robot and behaviour (``comply``: a follower, ``carry``: the leader, ...), the largest
placement error |(platform − end effector) − base_offset|, when it happened, and for how many
seconds it stayed above ``--over``. A carrying team whose followers swing shows as seconds off
by 0.3 m and more (the three-carrier swing of docs/team.md; steady carrying stays within a few
centimetres). A perception message counts against the last reference before it.
"""

import argparse
import dataclasses
import math
from pathlib import Path
import re
import sys
from typing import Dict, List, Optional, Sequence, Tuple

from omni_mm import msgs
from omni_mm.mission.recorder import recorded_messages

_TOPIC = re.compile(r'^/([^/]+)/(perception|reference)$')
MAX_GAP_S = 0.5     #: a longer gap between perception messages is not counted as time off


@dataclasses.dataclass
class Placement:
    """One robot in one behaviour: its largest placement error and the time off."""

    robot: str
    behaviour: str
    ticks: int = 0
    max_m: float = 0.0
    max_at_s: Optional[float] = None
    over_s: float = 0.0


def placements(path: Path, over_m: float = 0.12) -> List[Placement]:
    """
    Return the placement of every robot and behaviour in the recording at ``path``.

    :raises ValueError: on ``over_m`` <= 0, a file that is not an MCAP recording, or a
        recording without perception and references
    """
    if not over_m > 0.0:
        raise ValueError(f'over_m: must be > 0, got {over_m!r}')
    refs: Dict[str, dict] = {}
    last_t: Dict[str, float] = {}
    out: Dict[Tuple[str, str], Placement] = {}
    for topic, msg in recorded_messages(path, lambda name: _TOPIC.match(name) is not None):
        robot, kind = _TOPIC.match(topic).groups()
        try:
            data = msgs.decode_dict(kind, msg.data)
        except msgs.PayloadError:
            continue    # the nodes drop it too
        if kind == 'reference':
            refs[robot] = data
            continue
        t = float(data['stamp_s'])
        dt = t - last_t.get(robot, t)
        last_t[robot] = t
        ref = refs.get(robot)
        if ref is None or ref.get('base_offset') is None:
            continue
        x, y = data['pose'][0], data['pose'][1]
        ex, ey = data['ee'][:2]
        bx, by = ref['base_offset']
        error = math.hypot(x - ex - bx, y - ey - by)
        key = (robot, str(ref.get('behaviour', ref['mode'])))
        p = out.setdefault(key, Placement(*key))
        p.ticks += 1
        if error > p.max_m:
            p.max_m, p.max_at_s = error, t
        if error > over_m and 0.0 < dt <= MAX_GAP_S:
            p.over_s += dt
    if not out:
        raise ValueError(f'{path}: no /<robot>/perception with a /<robot>/reference '
                         f'(base_offset) before it')
    return [out[k] for k in sorted(out)]


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Print the placements; exit 0, or 2 on bad input (naming it)."""
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('recording', type=Path, help='MCAP file (mission --record)')
    parser.add_argument('--over', type=float, default=0.12,
                        help='placement error counted as off, m (default 0.12)')
    args = parser.parse_args(argv)
    try:
        result = placements(args.recording, args.over)
    except (ValueError, OSError) as error:
        print(f'error: {error}', file=sys.stderr)
        return 2
    print(f'{"robot":10s} {"behaviour":12s} {"ticks":>6s} {"max m":>7s} {"at s":>8s} '
          f'{"off s":>7s}  (off: error > {args.over:g} m)')
    for p in result:
        at = '-' if p.max_at_s is None else f'{p.max_at_s:.2f}'
        print(f'{p.robot:10s} {p.behaviour:12s} {p.ticks:6d} {p.max_m:7.3f} {at:>8s} '
              f'{p.over_s:7.2f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
