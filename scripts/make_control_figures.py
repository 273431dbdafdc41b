# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Generate the figures of docs/control.md (docs/figures/control_*.png) from the scenarios.

Run: ``.venv/bin/python scripts/make_control_figures.py [--out docs/figures]``. Every figure is
a closed-loop run of :mod:`omni_mm.control.experiments` (the same runs the tests assert on, with
a finer step where it shows).
"""

import argparse
import dataclasses
from pathlib import Path
import sys

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from omni_mm.control import experiments as sc  # noqa: E402
from omni_mm.control.closed_loop import tracking_error  # noqa: E402
from omni_mm.control.feedback_linearization import RegressorDynamics  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def _circles(ax, circles, body_radius=None):
    for c in circles:
        ax.add_patch(plt.Circle((c.x, c.y), c.radius, color='0.4'))
        if body_radius:
            ax.add_patch(plt.Circle((c.x, c.y), c.radius + body_radius, color='0.4',
                                    fill=False, ls=':'))


def chapter3(out: Path) -> None:
    """Write control_ch3_<n>link.png: paths and q(t) free, with one and two obstacles."""
    for n in (2, 3):
        fig, axes = plt.subplots(3, 2, figsize=(12, 11))
        for row, (title, course, amp) in enumerate((('free motion', None, 0.5),
                                                    ('one obstacle', 'one_left', 0.0),
                                                    ('two obstacles', 'two', 0.0))):
            run, circles = sc.chapter3(n, course, duration_s=30.0 if course else 20.0,
                                       dt=0.01, amplitude=amp,
                                       initial_error=0.03 if course is None else 0.0)
            _, rp = sc.robot(n)
            ax = axes[row, 0]
            _circles(ax, circles, rp.body_radius_m)
            ax.plot(run.x_d[:, 0], run.x_d[:, 1], 'k--', label='X_d (desired EE)')
            ax.plot(run.x_r[:, 0], run.x_r[:, 1], 'C1', label='X_r (after impedance)')
            ax.plot(run.ee[:, 0], run.ee[:, 1], 'C0', lw=0.8, label='end effector')
            ax.plot(run.q[:, 0], run.q[:, 1], 'C2', label='platform centre')
            ax.set_aspect('equal')
            ax.set_title(f'{n}-link, {title}: min clearance {run.clearance.min():.2f} m'
                         if circles else f'{n}-link, {title}: max error after 2 s '
                         f'{tracking_error(run)[run.t > 2].max() * 1e3:.3f} mm')
            ax.legend(fontsize=7, loc='lower right')
            ax = axes[row, 1]
            labels = ['x (m)', 'y (m)', 'theta (rad)'] + [f'q{i + 1} (rad)' for i in range(n)]
            for j, lab in enumerate(labels):
                ax.plot(run.t, run.q[:, j], label=lab)
            ax.set_xlabel('t (s)')
            ax.legend(fontsize=7, ncol=2)
            ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(out / f'control_ch3_{n}link.png', dpi=90)
        plt.close(fig)


def chapter4(out: Path) -> None:
    """Write control_ch4_romni.png, control_ch4_manipulator.png, control_ch4_rls.png."""
    base = sc.chapter4_base('two', duration_s=25.0, dt=0.005)
    _, rp = sc.robot(2)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    ax = axes[0]
    base_path = sc.PathReference((1.0, 0.5), 0.3, ee_in_base=(0.0, 0.0))
    _circles(ax, sc.course('two', sc.robot(2)[0], base_path), rp.body_radius_m)
    ax.plot(base['xi_d'][:, 0], base['xi_d'][:, 1], 'k--', label='desired')
    ax.plot(base['xi_r'][:, 0], base['xi_r'][:, 1], 'C1', label='impedance reference')
    ax.plot(base['xi'][:, 0], base['xi'][:, 1], 'C0', label='ROMNI (computed torque)')
    ax.set_aspect('equal')
    ax.set_title(f'ROMNI among obstacles, min clearance {base["clearance"].min():.2f} m')
    ax.legend(fontsize=7)
    ax = axes[1]
    for i in range(3):
        ax.plot(base['t'], base['axle_speeds'][:, i], label=f'omega{i + 1}')
    ax.set_xlabel('t (s)')
    ax.set_ylabel('axle speed (rad/s)')
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / 'control_ch4_romni.png', dpi=90)
    plt.close(fig)

    model, _ = sc.robot(2)
    wrong_pe = sc.physical_prior(2, 0.3, seed=0)
    params = sc.ControlParams.load(sc.config_dir() / 'control.yaml')
    rls, batch = sc.identify(model, wrong_pe, params)
    runs = {'exact parameters': sc.chapter4_manipulator(None, 10.0, 0.002)[0],
            'physical parameters +-30 %': sc.chapter4_manipulator(
                RegressorDynamics(model, wrong_pe), 10.0, 0.002)[0],
            'after RLS identification': sc.chapter4_manipulator(
                RegressorDynamics(model, rls.estimate), 10.0, 0.002)[0]}
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for name, run in runs.items():
        err = tracking_error(run)
        axes[0].semilogy(run.t[1:], np.maximum(err[1:], 1e-9),
                         label=f'{name}: max {err[run.t > 1].max() * 1e3:.4f} mm')
    axes[0].set_xlabel('t (s)')
    axes[0].set_ylabel('|p_E - X_d| (m)')
    axes[0].legend(fontsize=7)
    axes[0].grid(alpha=0.3)
    run = runs['exact parameters']
    for i in range(3):
        axes[1].plot(run.t, run.axle_speeds[:, i], label=f'omega{i + 1}')
    axes[1].set_xlabel('t (s)')
    axes[1].set_ylabel('axle speed (rad/s)')
    axes[1].set_title('mobile manipulator, computed torque')
    axes[1].legend()
    fig.tight_layout()
    fig.savefig(out / 'control_ch4_manipulator.png', dpi=90)
    plt.close(fig)

    truth = model.grouped_parameters()
    fig, ax = plt.subplots(figsize=(10, 4))
    idx = np.arange(truth.size)
    ax.bar(idx - 0.25, wrong_pe / truth - 1, 0.25, label='controller prior (physical +-30 %)')
    ax.bar(idx, rls.estimate / truth - 1, 0.25,
           label=f'RLS (cond {rls.condition_number:.0f})')
    ax.bar(idx + 0.25, batch.estimate / truth - 1, 0.25, label='batch LS')
    ax.set_xticks(idx, [f'Pe{i + 1}' for i in idx])
    ax.set_ylabel('relative error')
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / 'control_ch4_rls.png', dpi=90)
    plt.close(fig)


def identification(out: Path) -> str:
    """Write control_ch4_robot_data.png: identification on a robot's records; return a summary."""
    model, _ = sc.robot(2)
    params = sc.ControlParams.load(sc.config_dir() / 'control.yaml')
    prior = sc.physical_prior(2, 0.1, seed=3)
    good = sc.identify_on_robot_data(model, prior, params, seed=11)
    raw = sc.identify_on_robot_data(model, prior, params, seed=11, filtered=False)
    truth = good.truth
    names = [f'Pe{i + 1}' for i in range(len(prior))] + ['fc_axle'] + [
        f'fc{j + 1}' for j in range(model.n_arm)]
    fig, ax = plt.subplots(figsize=(11, 4.2))
    idx = np.arange(truth.size)
    n = len(prior)
    pad = [np.nan] * (truth.size - n)
    bars = (('servo prior (physical, 10 %)', np.r_[prior / truth[:n] - 1, pad]),
            (f'raw differences, batch (converged: {raw.batch.converged})',
             np.r_[raw.batch.estimate / truth[:n] - 1, pad]),
            (f'filtered, RLS (converged: {good.rls.converged})', good.rls.estimate / truth - 1),
            (f'filtered, batch (converged: {good.batch.converged})',
             good.batch.estimate / truth - 1))
    for k, (label, rel) in enumerate(bars):
        ax.bar(idx + (k - 1.5) * 0.2, np.clip(rel, -0.6, 0.6), 0.2, label=label)
    ax.axhspan(-0.05, 0.05, color='0.85', zorder=0)
    ax.set_ylim(-0.62, 0.62)
    ax.set_xticks(idx, names, fontsize=8)
    ax.set_ylabel('relative error (clipped at 60 %)')
    ax.set_title(f'identification on robot records: cond {good.batch.condition_number:.0f}, '
                 f'{good.saturated_fraction * 100:.0f} % of samples saturated')
    ax.legend(fontsize=7, loc='upper left')
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / 'control_ch4_robot_data.png', dpi=90)
    plt.close(fig)
    worst = lambda est, m: float(np.max(np.abs(est[:m] / truth[:m] - 1)))  # noqa: E731
    return (f'cond {good.batch.condition_number:.0f}, saturated {good.saturated_fraction:.3f}; '
            f'filtered RLS Pe1-8 {worst(good.rls.estimate, 8):.4f} all '
            f'{worst(good.rls.estimate, truth.size):.4f} val {good.rls.validation_residual:.4f}; '
            f'batch Pe1-8 {worst(good.batch.estimate, 8):.4f} all '
            f'{worst(good.batch.estimate, truth.size):.4f} val '
            f'{good.batch.validation_residual:.4f}; raw batch Pe1-8 '
            f'{worst(raw.batch.estimate, 8):.3f} val {raw.batch.validation_residual:.3f}, '
            f'RLS Pe1-8 {worst(raw.rls.estimate, 8):.3f} val {raw.rls.validation_residual:.3f}')


def whole_body(out: Path) -> None:
    """Write control_whole_body.png: the arm absorbing part of the deviation, course two."""
    fig, axes = plt.subplots(1, 3, figsize=(17, 4.6))
    _, rp = sc.robot(2)
    for red, name in ((False, 'yaw + placement (arm fixed)'),
                      (True, 'manipulability + obstacle_distance')):
        run, circles = sc.whole_body_run('two', red, dt=0.01)
        dev = np.linalg.norm(run.ee[:, :2] - run.x_d[:, :2], axis=1)
        line, = axes[0].plot(run.q[:, 0], run.q[:, 1], label=f'platform, {name}')
        axes[0].plot(run.ee[:, 0], run.ee[:, 1], '--', color=line.get_color(),
                     label=f'end effector, {name}')
        axes[1].plot(run.t, dev, color=line.get_color(),
                     label=f'{name}: max {dev.max():.2f} m, clearance '
                     f'{run.clearance.min():.2f} m')
        for j, style in ((3, '-'), (4, ':')):
            axes[2].plot(run.t, run.q[:, j] - run.q[0, j], style, color=line.get_color(),
                         label=f'q{j - 2} - q{j - 2}(0), {name}')
    axes[0].plot(run.x_d[:, 0], run.x_d[:, 1], 'k:', lw=0.8, label='X_d')
    _circles(axes[0], circles, rp.body_radius_m)
    axes[0].set_aspect('equal')
    axes[0].set_title('course two')
    axes[0].legend(fontsize=6, loc='upper center', bbox_to_anchor=(0.5, -0.12), ncol=2)
    axes[1].set_xlabel('t (s)')
    axes[1].set_ylabel('|p_E - X_d| (m)')
    axes[1].legend(fontsize=7)
    axes[1].grid(alpha=0.3)
    axes[2].set_xlabel('t (s)')
    axes[2].set_ylabel('arm joint change (rad)')
    axes[2].legend(fontsize=7)
    axes[2].grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / 'control_whole_body.png', dpi=90)
    plt.close(fig)


def _pareto_figure(out: Path, metrics) -> None:
    """Write control_ch5_pareto.png: lag along the path vs clearance, per course."""
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.2 * len(metrics), 4.2), sharey=True)
    colours = dict(zip(sc.CHAPTER5_SETTINGS, plt.rcParams['axes.prop_cycle'].by_key()['color']))
    for ax, (cname, row) in zip(np.atleast_1d(axes), metrics.items()):
        front = sc.pareto_front(row)
        for n, m in row.items():
            ax.scatter(m['max_lag_m'], m['clearance_m'], s=40 + 4 * m['peak_force_n'],
                       edgecolors=colours[n], linewidths=2.0,
                       facecolors=colours[n] if n in front else 'none',
                       label=n if cname == next(iter(metrics)) else None)
            ax.annotate(f"{m['free_rms_m'] * 1e3:.1f} mm\n{m['completion_s']:.1f} s",
                        (m['max_lag_m'], m['clearance_m']), fontsize=6,
                        xytext=(4, 4), textcoords='offset points')
        ax.set_title(cname)
        ax.set_xlabel('max lag along the path (m)')
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel('min clearance (m)')
    np.atleast_1d(axes)[0].legend(fontsize=7, loc='lower right')
    fig.suptitle('fixed vs fuzzy impedance: filled = Pareto front over free-space RMS, lag, '
                 'completion, clearance, peak |F_obs| (size); labels: free-space RMS, '
                 'completion of the 18 s reference', fontsize=9)
    fig.tight_layout()
    fig.savefig(out / 'control_ch5_pareto.png', dpi=90)
    plt.close(fig)


def chapter5(out: Path) -> str:
    """Write control_ch5_fuzzy.png, control_ch5_pareto.png; return the markdown tables."""
    metrics = sc.chapter5_metrics()
    fixed_names = tuple(sc.FIXED_SETTINGS) + ('fuzzy',)
    lines = ['| course | ' + ' | '.join(fixed_names) + ' |',
             '|---|' + '---|' * len(fixed_names)]
    for cname, row in metrics.items():
        cells = [f"{row[n]['free_rms_m'] * 1e3:.1f} mm / {row[n]['clearance_m']:.2f} m"
                 for n in fixed_names]
        lines.append(f'| {cname} | ' + ' | '.join(cells) + ' |')
    lines += ['', '| course | setting | free-space RMS | max lag | final lag | completion '
              '| clearance | peak force | front |', '|---|---|---|---|---|---|---|---|---|']
    for cname, row in metrics.items():
        front = sc.pareto_front(row)
        for n, m in row.items():
            lines.append(f"| {cname} | {n} | {m['free_rms_m'] * 1e3:.1f} mm | "
                         f"{m['max_lag_m']:.2f} m | {m['final_lag_m']:.2f} m | "
                         f"{m['completion_s']:.1f} s | {m['clearance_m']:.2f} m | "
                         f"{m['peak_force_n']:.0f} N | {'yes' if n in front else ''} |")
    _pareto_figure(out, metrics)
    model, rp = sc.robot(2)
    base = sc.ControlParams.load(sc.config_dir() / 'control.yaml')
    fuzzy = sc.FuzzyParams.load(sc.config_dir() / 'fuzzy.yaml')
    isotropic = dataclasses.replace(fuzzy, scheduled_axes='all')
    path = sc.straight_path(model)
    q0 = sc.initial_configuration(model, path(0.0), sc.ARM_POSTURE[2])
    ring = sc.Ring(rp.sonar.count, rp.sonar.mount_radius_m, rp.sonar.max_range_m)
    circles = sc.course('one_left', model, path)
    d0 = base.obstacle.influence_m
    fig, axes = plt.subplots(1, 3, figsize=(17, 4.8))
    for name, p, fz in (('fuzzy (path normal)', base.replace(fuzzy_enabled=True), fuzzy),
                        ('fuzzy, isotropic', base.replace(fuzzy_enabled=True), isotropic),
                        ('stiff', sc.fixed(base, *sc.FIXED_SETTINGS['stiff']), None),
                        ('soft', sc.fixed(base, *sc.FIXED_SETTINGS['soft']), None)):
        run = sc.simulate(model, sc.WholeBodyController(model, p, fz), path, q0, 22.0, 0.01,
                          circles=circles, ring=ring, body_radius=rp.body_radius_m,
                          sonar_every=10)
        err = tracking_error(run)
        axes[0].plot(run.q[:, 0], run.q[:, 1], label=f'{name}: min clearance '
                     f'{run.clearance.min():.2f} m')
        axes[1].plot(run.t, err * 1e3, label=f'{name}: free-space RMS '
                     f'{sc.free_space_rms(run, d0) * 1e3:.1f} mm')
        if name.startswith('fuzzy (path'):
            ax2 = axes[2]
            ax2.plot(run.t, run.impedance[:, 0], label='M_d (kg), normal')
            ax2.plot(run.t, run.impedance[:, 1], label='B_d (N s/m), normal')
            ax2.plot(run.t, run.impedance[:, 2], label='K_d (N/m), normal')
            ax2.plot(run.t, np.linalg.norm(run.f_obs, axis=1), 'k:', label='|F_obs| (N)')
            near = run.clearance < d0
            ax2.fill_between(run.t, 0, 45, where=near, color='0.9', label='not free space')
            ax2.set_xlabel('t (s)')
            ax2.set_title('Z_d scheduled by the fuzzy system (tangent: 1 kg, 40 N/m)')
            ax2.legend(fontsize=7)
            ax2.grid(alpha=0.3)
    _circles(axes[0], circles, rp.body_radius_m)
    axes[0].set_aspect('equal')
    axes[0].set_title('platform paths, course one_left')
    axes[0].legend(fontsize=7)
    axes[1].set_yscale('log')
    axes[1].set_ylim(1e-3, 2e3)
    axes[1].set_xlabel('t (s)')
    axes[1].set_ylabel('|p_E - X_d| (mm)')
    axes[1].set_title('tracking error')
    axes[1].legend(fontsize=7)
    axes[1].grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / 'control_ch5_fuzzy.png', dpi=90)
    plt.close(fig)
    return '\n'.join(lines)


def main(argv=None) -> int:
    """Generate every figure; print the chapter V table; return 0."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--out', type=Path, default=ROOT / 'docs' / 'figures')
    parser.add_argument('--chapters', nargs='+',
                        choices=('3', 'whole_body', '4', 'identification', '5'),
                        default=['3', 'whole_body', '4', 'identification', '5'],
                        help='chapters to regenerate (default: all)')
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    if '3' in args.chapters:
        chapter3(args.out)
    if 'whole_body' in args.chapters:
        whole_body(args.out)
    if '4' in args.chapters:
        chapter4(args.out)
    if 'identification' in args.chapters:
        print(identification(args.out))
    if '5' in args.chapters:
        print(chapter5(args.out))
    return 0


if __name__ == '__main__':
    sys.exit(main())
