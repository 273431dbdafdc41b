# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Draw a mission: the world with every path and event, and the time plots beside it.

Left: the world (walls, obstacles, the goal), each object's start and path, each platform's and
end effector's trajectory, and the events (object found, negotiation concluded, grasp, role
switch, lift, delivery, watchdog trip, collision) where they happened — the kind of figure of the
thesis' chapter VI. Right: distance to the goal, internal force on the carried objects, the
impedance parameters of each robot, and the watchdog trips, against simulated time.
Uses matplotlib's object API with the Agg canvas (no pyplot, no display needed). The file is
written atomically (:mod:`omni_mm.mission.atomic`).
"""

import math
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple

from matplotlib import patches, rcParams
from matplotlib.figure import Figure
from omni_mm.mission.atomic import atomic_write
from omni_mm.mission.report import MissionTrace

EVENT_STYLE = {
    'found': ('*', 'gold', 'object found'),
    'negotiated': ('D', 'tab:purple', 'negotiation concluded'),
    'grasp': ('o', 'tab:green', 'grasp'),
    'role_switch': ('^', 'tab:red', 'role switch'),
    'lift': ('s', 'tab:cyan', 'lift'),
    'delivery': ('P', 'tab:olive', 'delivery'),
    'watchdog': ('X', 'black', 'watchdog trip'),
    'collision': ('x', 'red', 'collision'),
}


def _where(trace: MissionTrace, event: Mapping[str, Any]) -> Optional[Tuple[float, float]]:
    """Return the place of an event: its robot's (or object's) position at that time."""
    t = event['t_s']
    best = None
    for sample in trace.samples:
        if sample['t'] > t + 1e-9 and best is not None:
            break
        robot, obj = event.get('robot'), event.get('object')
        if robot and robot in sample['robots']:
            best = sample['robots'][robot][0]
        elif obj and obj in sample['objects']:
            best = sample['objects'][obj][0]
    return best


def _world(ax, trace: MissionTrace) -> None:
    facts = trace.facts
    w, h = facts.world_size_m
    if w > 0 and h > 0:
        ax.add_patch(patches.Rectangle((0, 0), w, h, fill=False, lw=1.5, ec='0.3'))
        ax.set_xlim(-0.5, w + 0.5)
        ax.set_ylim(-0.5, h + 0.5)
    scripted = tuple(getattr(trace, 'scripted_obstacles', {}).values())
    for ob in tuple(facts.obstacles) + scripted:
        # obstacles of scripted events hatched (pale once removed again)
        style = {'color': '0.55'} if ob not in scripted else {
            'fc': '0.85' if ob.get('gone') else '0.7', 'ec': '0.4', 'hatch': '//'}
        if ob['kind'] == 'circle':
            ax.add_patch(patches.Circle(ob['center'], ob['radius'], **style))
        else:
            sx, sy = ob['size']
            cx, cy = ob['center']
            yaw = ob['yaw']
            corner = (cx - (sx * math.cos(yaw) - sy * math.sin(yaw)) / 2,
                      cy - (sx * math.sin(yaw) + sy * math.cos(yaw)) / 2)
            ax.add_patch(patches.Rectangle(corner, sx, sy, angle=math.degrees(yaw), **style))
    gx, gy = facts.goal
    ax.add_patch(patches.Circle((gx, gy), facts.goal_tolerance_m, fill=False, ls='--',
                                ec='tab:green', lw=1.5))
    ax.plot([gx], [gy], marker='*', color='tab:green', ms=12, ls='none', label='goal')
    for (oid, _), pose, length in zip(facts.objects, facts.object_poses, facts.object_lengths_m):
        x, y, yaw = pose
        dx, dy = math.cos(yaw) * length / 2, math.sin(yaw) * length / 2
        ax.plot([x - dx, x + dx], [y - dy, y + dy], color='saddlebrown', lw=4, alpha=0.5,
                solid_capstyle='butt')
        ax.annotate(oid, (x, y), textcoords='offset points', xytext=(4, 6), fontsize=8)


def _paths(ax, trace: MissionTrace) -> None:
    colors = rcParams['axes.prop_cycle'].by_key()['color']
    for i, rid in enumerate(sorted(trace.robots)):
        c = colors[i % len(colors)]
        base = [s['robots'][rid][0] for s in trace.samples if rid in s['robots']]
        ee = [s['robots'][rid][1] for s in trace.samples
              if rid in s['robots'] and s['robots'][rid][1] is not None]
        if base:
            ax.plot([p[0] for p in base], [p[1] for p in base], color=c, lw=1.5,
                    label=f'{rid} platform')
            ax.plot([base[0][0]], [base[0][1]], marker='o', mfc='white', mec=c, ls='none')
        if ee:
            ax.plot([p[0] for p in ee], [p[1] for p in ee], color=c, lw=0.8, ls=':',
                    label=f'{rid} end effector')
    for oid in sorted(trace.objects):
        path = [s['objects'][oid][0] for s in trace.samples if oid in s['objects']]
        if path:
            ax.plot([p[0] for p in path], [p[1] for p in path], color='saddlebrown', lw=2.5,
                    label=f'{oid} path')
    shown = set()
    for event in trace.events:
        style = EVENT_STYLE.get(event['kind'])
        where = _where(trace, event) if style else None
        if where is None:
            continue
        marker, color, label = style
        ax.plot([where[0]], [where[1]], marker=marker, color=color, ms=9, ls='none',
                mec='black', mew=0.5, label=None if label in shown else label, zorder=5)
        shown.add(label)


def _series(trace: MissionTrace) -> Dict[str, List[Tuple[float, float]]]:
    """Return distance-to-goal series: of each object, or of each robot without objects."""
    gx, gy = trace.facts.goal
    out: Dict[str, List[Tuple[float, float]]] = {}
    key = 'objects' if trace.objects else 'robots'
    for s in trace.samples:
        for name, value in s[key].items():
            p = value[0]
            out.setdefault(name, []).append((s['t'], math.hypot(p[0] - gx, p[1] - gy)))
    return out


def draw(trace: MissionTrace, report: Mapping[str, Any], path: Path) -> Path:
    """Draw the mission to ``path`` (png, pdf or svg by its suffix); return the path."""
    fig = Figure(figsize=(15, 8.5), layout='constrained')
    grid = fig.add_gridspec(4, 2, width_ratios=(1.25, 1.0))
    ax = fig.add_subplot(grid[:, 0])
    _world(ax, trace)
    _paths(ax, trace)
    ax.set_aspect('equal')
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')
    verdict = 'success' if report.get('success') else f'failure: {report.get("outcome")}'
    ax.set_title(f'{trace.facts.name}: {verdict} at t = {trace.sim_time_s:.1f} s', fontsize=11)
    ax.legend(loc='upper left', fontsize=7, ncol=2, framealpha=0.8)
    ax.grid(True, alpha=0.3)

    ax_d = fig.add_subplot(grid[0, 1])
    for name, series in sorted(_series(trace).items()):
        ax_d.plot([t for t, _ in series], [d for _, d in series], label=name)
    ax_d.axhline(trace.facts.goal_tolerance_m, color='tab:green', ls='--', lw=0.8)
    ax_d.set_ylabel('distance to\ngoal (m)')

    ax_f = fig.add_subplot(grid[1, 1], sharex=ax_d)
    for oid in sorted(trace.objects):
        pts = [(s['t'], s['objects'][oid][1]) for s in trace.samples
               if oid in s['objects'] and s['objects'][oid][1] is not None]
        if pts:
            ax_f.plot([t for t, _ in pts], [f for _, f in pts], label=oid)
    ax_f.set_ylabel('internal\nforce (N)')

    ax_i = fig.add_subplot(grid[2, 1], sharex=ax_d)
    for rid, series in sorted(trace.impedance_series.items()):
        for k, (name, ls) in enumerate((('M_d', '-'), ('B_d', '--'), ('K_d', ':'))):
            values = [v[k + 1] for v in series] + [series[-1][k + 1]]
            times = [v[0] for v in series] + [max(trace.sim_time_s, series[-1][0])]
            if any(v > 0 for v in values):
                ax_i.step(times, values, where='post', ls=ls, label=f'{rid} {name}')
    if trace.impedance_series:
        ax_i.set_yscale('symlog', linthresh=1.0)
    ax_i.set_ylabel('impedance\nM, B, K')

    ax_w = fig.add_subplot(grid[3, 1], sharex=ax_d)
    for rid in sorted(trace.robots):
        times = sorted(t for t, r in trace.trips if r == rid)
        if times or trace.samples:
            ax_w.step([0.0] + times + [trace.sim_time_s],
                      [0] + list(range(1, len(times) + 1)) + [len(times)], where='post',
                      label=rid)
    ax_w.set_ylabel('watchdog\ntrips')
    ax_w.set_xlabel('simulated time (s)')
    for a in (ax_d, ax_f, ax_i, ax_w):
        a.grid(True, alpha=0.3)
        a.set_xlim(0.0, max(trace.sim_time_s, 1e-3))
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7, loc='upper right', ncol=2)
        else:
            a.text(0.5, 0.5, 'no data', transform=a.transAxes, ha='center', va='center',
                   color='0.5')
        for event in trace.events:
            if event['kind'] in ('delivery', 'role_switch'):
                a.axvline(event['t_s'], color=EVENT_STYLE[event['kind']][1], lw=0.6, alpha=0.6)
    path = Path(path)
    with atomic_write(path) as stream:
        fig.savefig(stream, format=path.suffix.lstrip('.').lower() or 'png', dpi=110)
    return path
