# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Unit tests of the control laws: configuration, filter, forces, fuzzy, identification, IK."""

import dataclasses
import math
from pathlib import Path

import numpy as np
from omni_mm.control.closed_loop import Circle, Ring, ring_ranges
from omni_mm.control.extended_jacobian import WholeBodyIK
from omni_mm.control.feedback_linearization import saturate_affine
from omni_mm.control.fuzzy import FuzzyImpedance, FuzzyParams, MembershipFunction
from omni_mm.control.identification import (batch_least_squares, RecursiveLeastSquares,
                                            savitzky_golay, scaled_condition_number,
                                            zero_phase)
from omni_mm.control.impedance import critical_damping, ImpedanceFilter, zoh_matrices
from omni_mm.control.obstacle_force import obstacle_force
from omni_mm.control.params import (ComplyParams, ConfigError, ControlParams, ForceGuardParams,
                                    IkParams, ObstacleForceParams)
from omni_mm.control.pipeline import Reference, WholeBodyController
from omni_mm.control.potential_field import potential_field_velocity
from omni_mm.control.vfh import vfh_velocity
from omni_mm.models.mobile_manipulator import MobileManipulator
from omni_mm.models.params import load_robot_params
from omni_mm.params import from_mapping, load_yaml
from omni_mm.world.sensors import Scene, sonar_true_ranges, SonarModel
import pytest

CONFIG = Path(__file__).resolve().parent.parent / 'config'


@pytest.fixture(scope='module')
def model():
    return MobileManipulator.from_params(load_robot_params(CONFIG / 'robot.yaml'))


@pytest.fixture(scope='module')
def model3():
    return MobileManipulator.from_params(load_robot_params(CONFIG / 'robot_3link.yaml'))


@pytest.fixture(scope='module')
def params():
    return ControlParams.load(CONFIG / 'control.yaml')


# ------------------------------------------------------------------------------- configuration
def test_yaml_keys_validate_and_mirror_defaults():
    section = load_yaml(CONFIG / 'control.yaml')['control']['ros__parameters']
    loaded = from_mapping(ControlParams, section)
    for group, values in section.items():
        if isinstance(values, dict):
            assert set(values) == set(getattr(loaded, group).__dataclass_fields__), group
    fuzzy = FuzzyParams.load(CONFIG / 'fuzzy.yaml')
    assert len(fuzzy.rules) >= 3


@pytest.mark.parametrize('section, key, value, message', [
    ('impedance', 'mass_kg', 0.0, 'impedance.mass_kg'),
    ('ik', 'method', 'magic', 'ik.method'),
    ('obstacle', 'influence_m', -1.0, 'obstacle.influence_m'),
    ('ik', 'typo_gain', 1.0, 'unknown parameter'),
])
def test_bad_values_name_the_parameter(section, key, value, message):
    with pytest.raises(ConfigError, match=message.replace('.', r'\.')):
        from_mapping(ControlParams, {section: {key: value}})


def test_fuzzy_config_errors_are_clear(tmp_path):
    bad = tmp_path / 'fuzzy.yaml'
    bad.write_text('fuzzy:\n  inputs: [{name: force, sets: [{label: weak, shape: left, '
                   'points: [0.5, 3.0]}]}]\n  rules: [{when: [force is huge]}]\n')
    with pytest.raises(ConfigError, match='no set .huge.'):
        FuzzyParams.load(bad)
    with pytest.raises(ConfigError, match='increasing'):
        MembershipFunction('x', 'triangle', (3.0, 1.0, 2.0))


def test_extended_method_needs_a_square_jacobian(model):
    with pytest.raises(ValueError, match='additional task rows'):
        WholeBodyIK(model, IkParams(additional_tasks=('platform_yaw',)))


# ---------------------------------------------------------------------------- impedance filter
def test_exact_discretisation_matches_the_analytic_step_response():
    m, k = 2.0, 50.0
    b = critical_damping(m, k)
    filt = ImpedanceFilter(m, b, k, dim=1)
    f, dt = 10.0, 0.05
    w = math.sqrt(k / m)
    for i in range(1, 41):
        e, _, _ = filt.step([f], dt)
        t = i * dt
        exact = f / k * (1.0 - (1.0 + w * t) * math.exp(-w * t))
        assert e[0] == pytest.approx(exact, abs=1e-12)


@pytest.mark.parametrize('m, b, k', [(1.0, 0.0, 10.0), (1.0, 3.0, 0.0), (1.0, 0.0, 0.0),
                                     (0.5, 40.0, 2.0)])
def test_zoh_matrices_match_fine_integration(m, b, k):
    dt = 0.1
    phi, gamma = zoh_matrices(m, b, k, dt)
    x = np.array([0.3, -0.2])
    f = 1.5
    y = x.copy()
    h = dt / 20000
    for _ in range(20000):   # midpoint rule, error O(h^2)
        acc = (f - b * y[1] - k * y[0]) / m
        mid = y + 0.5 * h * np.array([y[1], acc])
        y = y + h * np.array([mid[1], (f - b * mid[1] - k * mid[0]) / m])
    np.testing.assert_allclose(phi @ x + gamma * f, y, atol=1e-8)


def test_implicit_filter_is_stable_for_a_large_step_and_converges_to_f_over_k():
    filt = ImpedanceFilter(0.1, 0.0, 1e4, dim=2, method='implicit')
    for _ in range(2000):
        e, _, _ = filt.step([5.0, -5.0], 0.1)
    np.testing.assert_allclose(e, [5e-4, -5e-4], rtol=1e-6)


def test_critically_damped_filter_does_not_overshoot_and_offset_is_bounded():
    filt = ImpedanceFilter(1.0, critical_damping(1.0, 10.0), 10.0, max_offset=0.5)
    history = [filt.step([3.0, 0.0], 0.01)[0][0] for _ in range(1000)]
    assert max(history) <= 0.3 + 1e-9
    assert history[-1] == pytest.approx(0.3, abs=1e-6)
    for _ in range(500):
        e, _, _ = filt.step([100.0, 0.0], 0.01)
    assert np.linalg.norm(e) <= 0.5 + 1e-12


def _echo_damper(c, bearings):
    u = np.array([[math.cos(b), math.sin(b)] for b in bearings])
    return c * (u.T @ u)


def test_damped_step_without_a_damper_is_the_backward_euler_step():
    damped = ImpedanceFilter(0.5, 3.2, 5.0, method='exact')
    implicit = ImpedanceFilter(0.5, 3.2, 5.0, method='implicit')
    for f in ([4.0, -2.0], [0.0, 1.0], [-3.0, 0.5]):
        a = damped.step_damped(f, 0.05, np.zeros((2, 2)), [0.0, 0.0])
        b = implicit.step(f, 0.05)
        for x, y in zip(a, b):
            np.testing.assert_allclose(x, y, atol=1e-12)


@pytest.mark.parametrize('c', [5.0, 25.0, 1e4])
def test_damped_step_dissipates_along_the_echoes_and_leaves_the_motion_across(c):
    # the discrete energy 1/2 M |e'|^2 + 1/2 K |e|^2 never grows (backward Euler with B, D >= 0)
    # for any D dt / M (the explicit damper, a force on the velocity a step late, overshoots
    # once D dt / M nears 1: 2.5 here at 25 N s/m)
    m, k, dt = 0.5, 5.0, 0.05
    filt = ImpedanceFilter(m, 0.0, k)
    free = ImpedanceFilter(m, 0.0, k, method='implicit')
    for f in (filt, free):
        f.reset([0.2, -0.1], [0.8, 0.6])
    d = _echo_damper(c, [0.0, math.pi])              # echoes ahead and behind, along x
    energy = 0.5 * m * filt.ed @ filt.ed + 0.5 * k * filt.e @ filt.e
    for step in range(100):
        a = filt.step_damped([0.0, 0.0], dt, d, [0.0, 0.0])
        b = free.step([0.0, 0.0], dt)
        new = 0.5 * m * filt.ed @ filt.ed + 0.5 * k * filt.e @ filt.e
        assert new <= energy + 1e-12
        energy = new
        if step == 0:       # along the echoes it brakes at once
            assert 0.0 <= a[1][0] < b[1][0]
        # across the echoes (y) the damper does nothing: the undamped backward-Euler step
        assert a[0][1] == pytest.approx(b[0][1], abs=1e-12)
        assert a[1][1] == pytest.approx(b[1][1], abs=1e-12)


def test_damped_step_brakes_the_desired_motion_toward_an_echo():
    # at rest on the desired path, the path moving at 0.4 m/s toward an echo ahead (x): the
    # deviation's rate opposes it along x (it brakes the reference), and is zero along y
    filt = ImpedanceFilter(0.5, 3.2, 5.0)
    e, ed, _ = filt.step_damped([0.0, 0.0], 0.05, _echo_damper(25.0, [0.0]), [0.4, 0.3])
    assert -0.4 < ed[0] < 0.0 and e[0] < 0.0
    assert ed[1] == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(ValueError, match='damping'):
        filt.step_damped([0.0, 0.0], 0.05, [[1.0, 0.0]], [0.0, 0.0])
    with pytest.raises(ValueError, match='dt'):
        filt.step_damped([0.0, 0.0], 0.0, np.zeros((2, 2)), [0.0, 0.0])


def test_damped_step_in_the_path_frame_keeps_each_axis_its_impedance():
    # path along x: tangent (M 1, B 6.3, K 40), normal the scheduled (0.5, 3.2, 5); without a
    # damper each axis is that axis' backward-Euler step
    filt = ImpedanceFilter(0.5, 3.2, 5.0)
    tangent = ImpedanceFilter(1.0, 6.3, 40.0, method='implicit')
    normal = ImpedanceFilter(0.5, 3.2, 5.0, method='implicit')
    for _ in range(20):
        e, ed, _ = filt.step_damped([2.0, -3.0], 0.05, np.zeros((2, 2)), [0.3, 0.0],
                                    tangent=[1.0, 0.0], tangent_impedance=(1.0, 6.3, 40.0))
        et, _, _ = tangent.step([2.0, 2.0], 0.05)
        en, _, _ = normal.step([-3.0, -3.0], 0.05)
        assert e[0] == pytest.approx(et[0], abs=1e-12)
        assert e[1] == pytest.approx(en[0], abs=1e-12)


# ----------------------------------------------------------------------------- obstacle force
def test_force_points_away_from_the_echo_and_rotates_into_the_world():
    p = ObstacleForceParams(law='linear', influence_m=1.0, spring_n_per_m=10.0)
    bearings = np.array([0.0, math.pi / 2, math.pi, -math.pi / 2])
    ranges = np.array([0.4, np.inf, 2.0, np.inf])   # echo ahead only
    out = obstacle_force(ranges, bearings, math.pi / 2, p)
    np.testing.assert_allclose(out.force_base, [-6.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(out.force_world, [0.0, -6.0], atol=1e-12)
    assert out.closest_m == 0.4 and out.active == 1
    none = obstacle_force(np.array([1.0, 1.5, np.inf, 3.0]), bearings, 0.0, p)
    np.testing.assert_allclose(none.force_world, 0.0)


def test_potential_law_grows_without_bound_until_the_clip():
    p = ObstacleForceParams(law='potential', influence_m=1.0, potential_gain_n_m2=1.0,
                            max_force_n=50.0)
    mags = [np.linalg.norm(obstacle_force([d], [0.0], 0.0, p).force_base)
            for d in (0.9, 0.5, 0.3, 0.2, 0.01)]
    assert all(a < b for a, b in zip(mags[:3], mags[1:4]))
    assert mags[1] == pytest.approx((1 / 0.5 - 1) / 0.25)
    assert mags[-1] == pytest.approx(50.0)


def test_ring_ray_cast_hits_a_circle_ahead():
    ranges = ring_ranges((0.0, 0.0, 0.0), [Circle(2.0, 0.0, 0.5)], Ring(4, 0.3, 3.0))
    assert ranges[0] == pytest.approx(1.2)
    assert np.all(np.isinf(ranges[1:]))


# ------------------------------------------------------------------------------ fuzzy system
def _simpful_system(fp):
    simpful = pytest.importorskip('simpful')
    fs = simpful.FuzzySystem(show_banner=False, verbose=False,
                             operators=['AND_PRODUCT'] if fp.t_norm == 'product' else None)
    for var in fp.inputs:
        terms = []
        for mf in var.sets:
            p = mf.points
            if mf.shape == 'triangle':
                f = simpful.Triangular_MF(*p)
            elif mf.shape == 'trapezoid':
                f = simpful.Trapezoidal_MF(*p)
            elif mf.shape == 'gaussian':
                f = simpful.Gaussian_MF(*p)
            elif mf.shape == 'left':
                f = simpful.Trapezoidal_MF(-1e6, -1e6, p[0], p[1])
            else:
                f = simpful.Trapezoidal_MF(p[0], p[1], 1e6, 1e6)
            terms.append(simpful.FuzzySet(function=f, term=mf.label))
        fs.add_linguistic_variable(var.name, simpful.LinguisticVariable(
            terms, universe_of_discourse=[-1e3, 1e3]))
    rules = []
    for i, rule in enumerate(fp.rules):
        fs.set_crisp_output_value(f'm{i}', rule.then.mass_kg)
        fs.set_crisp_output_value(f'k{i}', rule.then.stiffness_n_per_m)
        cond = ' AND '.join(f'({a.split()[0]} IS {a.split()[2]})' for a in rule.when)
        rules += [f'IF {cond} THEN (M IS m{i})', f'IF {cond} THEN (K IS k{i})']
    fs.add_rules(rules)
    return fs


def test_fuzzy_evaluator_matches_simpful():
    fp = FuzzyParams.load(CONFIG / 'fuzzy.yaml')
    ours = FuzzyImpedance(fp)
    fs = _simpful_system(fp)
    rng = np.random.default_rng(3)
    for force in np.concatenate([[0.0, 0.5, 3.0, 8.0], rng.uniform(0.0, 12.0, 20)]):
        fs.set_variable('force', float(force))
        out = fs.Sugeno_inference(['M', 'K'])
        m, b, k = ours.evaluate(force=float(force))
        assert m == pytest.approx(out['M'], rel=1e-9)
        assert k == pytest.approx(out['K'], rel=1e-9)
        assert b == pytest.approx(critical_damping(m, k), rel=1e-12)


def test_fuzzy_weak_force_is_stiff_strong_force_is_soft():
    ours = FuzzyImpedance(FuzzyParams.load(CONFIG / 'fuzzy.yaml'))
    m0, _, k0 = ours.evaluate(force=0.0)
    m1, _, k1 = ours.evaluate(force=50.0)
    assert k0 > 5 * k1 and m0 > m1
    ks = [ours.evaluate(force=f)[2] for f in np.linspace(0.0, 10.0, 41)]
    assert all(a >= b - 1e-12 for a, b in zip(ks, ks[1:]))   # monotone schedule


# ---------------------------------------------------------------------------- identification
def test_rls_and_batch_recover_synthetic_parameters_and_refuse_without_excitation(params):
    rng = np.random.default_rng(7)
    truth = np.array([3.0, -1.0, 0.5, 2.0])
    rls = RecursiveLeastSquares(4, params.identification, initial=np.ones(4))
    ys, bs = [], []
    for _ in range(400):
        y = rng.normal(size=(2, 4))
        b = y @ truth + rng.normal(scale=1e-3, size=2)
        rls.update(y, b)
        ys.append(y)
        bs.append(b)
    np.testing.assert_allclose(rls.estimate, truth, atol=1e-3)
    assert rls.converged and rls.condition_number < 10.0
    batch = batch_least_squares(np.array(ys), np.array(bs), params.identification)
    np.testing.assert_allclose(batch.estimate, truth, atol=1e-3)
    assert batch.excited
    # columns 2 and 3 always equal: not identifiable, so never "converged"
    rls = RecursiveLeastSquares(4, params.identification, initial=np.ones(4))
    for _ in range(400):
        y = rng.normal(size=(2, 4))
        y[:, 3] = y[:, 2]
        rls.update(y, y @ truth)
    assert not rls.excited and not rls.converged
    assert scaled_condition_number(np.array([[1.0, 1.0], [2.0, 2.0]])) > 1e12


def test_rls_convergence_is_decided_on_held_out_residuals_not_on_the_update_size(params):
    # a tiny initial covariance: every update is small from the first sample on, the estimate
    # stays wrong; the a-priori residuals show it
    rng = np.random.default_rng(3)
    truth = np.array([3.0, -1.0, 0.5, 2.0])
    ident = dataclasses.replace(params.identification, initial_covariance=1e-6)
    rls = RecursiveLeastSquares(4, ident, initial=np.ones(4))
    for _ in range(400):
        y = rng.normal(size=(2, 4))
        before = rls.estimate.copy()
        rls.update(y, y @ truth)
        assert np.linalg.norm(rls.estimate - before) < 1e-3 * np.linalg.norm(before)
    assert rls.excited and not rls.converged
    assert rls.validation_residual > 0.5
    # batch LS: a fit that does not explain the held-out part is not converged either
    ys = rng.normal(size=(300, 2, 4))
    bs = np.einsum('kij,j->ki', ys, truth)
    bs[200:] *= 1.5                               # the held-out 30 % follow another law
    batch = batch_least_squares(ys, bs, params.identification)
    assert batch.excited and batch.validation_residual > 0.2 and not batch.converged
    assert batch_least_squares(ys[:200], bs[:200], params.identification).converged


def test_savitzky_golay_weights_differentiate_polynomials_exactly():
    dt = 0.01
    t = np.arange(200) * dt
    x = 1.0 + 2.0 * t - 3.0 * t ** 2 + 0.5 * t ** 4
    d = zero_phase(x, savitzky_golay(10, 4, 1, dt))
    np.testing.assert_allclose(d, (2.0 - 6.0 * t + 2.0 * t ** 3)[10:-10], atol=1e-9)
    np.testing.assert_allclose(zero_phase(x, savitzky_golay(10, 4, 0, dt)), x[10:-10],
                               atol=1e-9)
    with pytest.raises(ValueError, match='savitzky_golay'):
        savitzky_golay(2, 5, 1, dt)


# ------------------------------------------------------------------------------- baselines
@pytest.mark.parametrize('method', ['potential_field', 'vfh'])
def test_baselines_reach_the_goal_around_an_obstacle(params, method):
    ring = Ring(16, 0.3, 3.0)
    circles = [Circle(2.5, 0.25, 0.4)]
    p, goal, dt = np.array([0.0, 0.0]), np.array([5.0, 0.0]), 0.05
    worst = np.inf
    for _ in range(1000):
        ranges = ring_ranges((p[0], p[1], 0.0), circles, ring)
        if method == 'vfh':
            v = vfh_velocity(p, goal, ranges, ring.bearings, 0.0, params.vfh).velocity
        else:
            v = potential_field_velocity(p, goal, ranges, ring.bearings, 0.0,
                                         params.potential_field)
        p = p + v * dt
        worst = min(worst, math.hypot(p[0] - 2.5, p[1] - 0.25) - 0.4 - 0.3)
    assert np.linalg.norm(p - goal) < 0.1
    assert worst > 0.0


# ---------------------------------------------------------------------------------- IK, DLS
@pytest.mark.parametrize('method', ['extended', 'pseudoinverse'])
def test_velocity_ik_reproduces_the_task_rates(model, method):
    tasks = ('platform_yaw', 'platform_offset')
    ik = WholeBodyIK(model, IkParams(method=method, additional_tasks=tasks,
                                     position_gain_per_s=0.0, nullspace_gain=0.0))
    rng = np.random.default_rng(1)
    q = np.array([0.5, -0.2, 0.3, -0.6, 1.2])
    xd_ee = rng.normal(size=2)
    ref = ik.reference(model.end_effector(q), xd_ee, np.zeros(2), q, (q[2], 0.2, 0.0),
                       np.vstack([q[:2] - model.end_effector(q), np.zeros(2), np.zeros(2)]))
    res = ik.velocity(q, ref)
    np.testing.assert_allclose(model.jacobian(q) @ res.value, xd_ee, atol=1e-10)
    if method == 'extended':
        assert res.value[2] == pytest.approx(0.2)
    assert not res.singular


def test_acceleration_ik_matches_the_task_acceleration(model3):
    ik = WholeBodyIK(model3, IkParams(kp_per_s2=0.0, kv_per_s=0.0))
    q = np.array([0.1, 0.2, 0.3, -0.5, 1.0, 0.4])
    qd = np.array([0.2, -0.1, 0.3, 0.5, -0.4, 0.2])
    rng = np.random.default_rng(2)
    xdd = rng.normal(size=6)
    ref = ik.reference(model3.end_effector(q), np.zeros(3), xdd[:3], q,
                       (q[2], 0.0, xdd[3]), np.vstack([np.zeros(2), np.zeros(2), xdd[4:]]))
    ref = ref._replace(x=ik.task_value(q), xd=ik.task_jacobian(q) @ qd)
    res = ik.acceleration(q, qd, ref)
    lhs = ik.task_jacobian(q) @ res.value + ik.task_jacobian_dot(q, qd) @ qd
    np.testing.assert_allclose(lhs, xdd, atol=1e-9)


def test_arm_joint_does_not_wind_up_over_a_long_run_of_heading_changes(model, params):
    # the end effector drives on, the heading reference jumps to a random new direction every
    # 3 s (as the behaviours' motion.face_motion does) with the matching placement; the tasks fix
    # q1 only modulo 2 pi: the chosen yaw error must keep it near joint_q1_rad (before: 32 rad)
    ctl = WholeBodyController(model, params)
    q = np.array([0.0, 0.0, 0.0, -math.pi / 4.0, math.pi / 2.0])
    ctl.reset(q)
    offset_base = model.end_effector(q)[:2] - q[:2]
    rng = np.random.default_rng(1)
    dt, heading, worst = 0.02, 0.0, 0.0
    x = model.end_effector(q)[:2].copy()
    for k in range(int(600.0 / dt)):
        if k % 150 == 0:
            heading += rng.uniform(-math.pi, math.pi)
        yaw = float(q[2])
        theta_d = yaw + (heading - yaw + math.pi) % (2.0 * math.pi) - math.pi
        c, s = math.cos(theta_d), math.sin(theta_d)
        placement = -np.array([c * offset_base[0] - s * offset_base[1],
                               s * offset_base[0] + c * offset_base[1]])
        v = 0.3 * np.array([math.cos(heading), math.sin(heading)])
        x = x + v * dt
        out = ctl.step(k * dt, q, np.zeros(5), Reference(x_d=x, xd_d=v, xdd_d=np.zeros(2),
                                                         theta_d=theta_d,
                                                         base_offset=placement),
                       np.zeros(2), dt)
        q = q + out.qd_cmd * dt
        worst = max(worst, abs(q[3] - params.ik.joint_q1_rad))
    assert worst <= 1.25 * math.pi + 0.3
    # the tasks still hold: end effector on its reference, the arm back in its posture
    assert np.linalg.norm(model.end_effector(q)[:2] - x) < 0.02
    assert math.remainder(q[3] + math.pi / 4.0, 2.0 * math.pi) == pytest.approx(0.0, abs=0.02)


@pytest.mark.parametrize('turn', [1.0, -1.0])
def test_a_yaw_ramp_across_pi_with_a_world_fixed_placement_is_followed(model, params, turn):
    # the platform turns once on the spot under a fixed end effector and a world-fixed
    # placement, its yaw reference wrapped to [-pi, pi): the references themselves wind q1 by
    # a full turn; the yaw must follow its ramp across +-pi without an extra platform turn
    # (before: the unwinding injected a 2 pi yaw error half-way)
    ctl = WholeBodyController(model, params)
    yaw0, rate, dt = math.copysign(2.5, turn), turn * 2.0 * math.pi / 16.0, 0.02
    q = np.array([0.0, 0.0, yaw0, -0.6, 1.8])
    ctl.reset(q)
    x = model.end_effector(q)[:2].copy()
    placement = q[:2] - x
    worst_yaw = worst_ee = worst_placement = 0.0
    for k in range(int(round(16.0 / dt))):
        yaw_d = yaw0 + rate * k * dt
        out = ctl.step(k * dt, q, np.zeros(5),
                       Reference(x_d=x, xd_d=np.zeros(2), xdd_d=np.zeros(2),
                                 theta_d=(math.remainder(yaw_d, 2.0 * math.pi), rate, 0.0),
                                 base_offset=placement), np.zeros(2), dt)
        q = q + out.qd_cmd * dt
        worst_yaw = max(worst_yaw, abs(q[2] - yaw_d - rate * dt))
        worst_ee = max(worst_ee, float(np.linalg.norm(model.end_effector(q)[:2] - x)))
        worst_placement = max(worst_placement, float(np.linalg.norm(
            q[:2] - model.end_effector(q)[:2] - placement)))
    assert worst_yaw < 0.01                      # rad: the ramp, never a turn more
    assert worst_ee < 1e-3 and worst_placement < 1e-3     # m
    # one platform turn: the arm is back in its posture with q1 wound by the reference
    np.testing.assert_allclose(q[3:], [-0.6 - turn * 2.0 * math.pi, 1.8], atol=0.01)


def test_damped_least_squares_stays_bounded_at_a_singularity(model, params):
    # placement that needs the arm fully stretched: q2 = 0, the extended Jacobian is singular
    ik = WholeBodyIK(model, params.ik)
    q = np.array([0.0, 0.0, 0.0, 0.0, 0.0])
    ref = ik.reference(model.end_effector(q) + np.array([0.05, 0.0]), np.array([0.5, 0.0]),
                       np.zeros(2), q)
    res = ik.velocity(q, ref)
    assert res.singular and res.sigma_min < params.ik.singular_threshold
    assert np.all(np.isfinite(res.value)) and np.linalg.norm(res.value) < 50.0


def test_affine_saturation_keeps_the_direction():
    a, b, lim = np.array([10.0, -4.0]), np.array([1.0, 0.0]), np.array([3.0, 3.0])
    tau, sat, alpha = saturate_affine(a, b, lim)
    assert sat and alpha == pytest.approx(0.2)
    np.testing.assert_allclose(tau, alpha * a + b)
    tau, sat, alpha = saturate_affine(a * 0.1, b, lim)
    assert not sat and alpha == 1.0


# ------------------------------------------------------------------------------ pipeline API
def test_pipeline_step_outputs_and_errors(model, params):
    ctl = WholeBodyController(model, params)
    q = np.array([1.0, 2.0, math.pi / 2, -0.6, 1.2])
    ctl.reset(q)
    ee = model.end_effector(q)
    ref = Reference(ee, np.array([0.2, 0.0]), np.zeros(2))
    out = ctl.step(0.0, q, np.zeros(5), ref, np.zeros(2), 0.02)
    assert out.qd_cmd.shape == (5,) and out.joint_velocities.shape == (2,)
    c, s = math.cos(q[2]), math.sin(q[2])
    np.testing.assert_allclose(out.twist_base[:2], [c * out.qd_cmd[0] + s * out.qd_cmd[1],
                                                    -s * out.qd_cmd[0] + c * out.qd_cmd[1]])
    assert out.tau is None and not out.singular
    np.testing.assert_allclose(model.jacobian(q) @ out.qd_cmd, [0.2, 0.0], atol=1e-9)
    dyn = ctl.step(0.02, q, np.zeros(5), ref, np.zeros(2), 0.02, mode='dynamic')
    assert dyn.tau.shape == (5,)
    with pytest.raises(ValueError, match='mode'):
        ctl.step(0.0, q, np.zeros(5), ref, np.zeros(2), 0.02, mode='fly')
    with pytest.raises(ValueError, match='f_obs'):
        ctl.step(0.0, q, np.zeros(5), ref, np.array([np.nan, 0.0]), 0.02)


def test_comply_mode_yields_to_the_wrist_force(model, params):
    ctl = WholeBodyController(model, params)
    q = np.array([0.0, 0.0, 0.0, -0.6, 1.2])
    ctl.reset(q)
    ee = model.end_effector(q)
    ref = Reference(ee, np.zeros(2), np.zeros(2))
    for k in range(100):
        out = ctl.step(k * 0.02, q, np.zeros(5), ref, np.zeros(2), 0.02, 'comply',
                       f_wrist=np.array([10.0, 0.0]))
        q = q + out.qd_cmd * 0.02
    moved = model.end_effector(q) - ee
    assert moved[0] > 0.2 and abs(moved[1]) < 0.02
    assert out.qd_cmd[0] > 0.1      # the platform follows the pull, not only the arm


def test_a_complying_follower_moves_its_platform_within_the_comply_speed_bound(model, params):
    # the whole robot 0.3 m from its reference (end effector and placement): the closed-loop
    # IK asks 10/s x 0.3 m = 3 m/s of the platform, no joint rate; in kinematic mode that is
    # scaled into the robot's 1 m/s, for a complying follower into comply.max_speed_mps
    q = np.array([0.0, 0.0, 0.0, -0.6, 1.2])
    ee = model.end_effector(q)
    ref = Reference(ee + np.array([0.3, 0.0]), np.zeros(2), np.zeros(2), 0.0, q[:2] - ee)
    speeds = {}
    for mode in ('kinematic', 'comply'):
        ctl = WholeBodyController(model, params)
        ctl.reset(q)
        out = ctl.step(0.0, q, np.zeros(5), ref, np.zeros(2), 0.05, mode, f_wrist=np.zeros(2))
        assert np.abs(out.joint_velocities).max() < 1e-9
        speeds[mode] = math.hypot(out.qd_cmd[0], out.qd_cmd[1])
        assert out.saturated
    assert speeds['kinematic'] == pytest.approx(params.limits.max_platform_speed_m_s)
    assert speeds['comply'] == pytest.approx(params.comply.max_speed_mps)
    assert params.comply.max_speed_mps < params.limits.max_platform_speed_m_s
    with pytest.raises(ConfigError, match='comply.max_speed_mps'):
        ComplyParams(max_speed_mps=0.0)


@pytest.mark.parametrize('where', ['reference', 'admittance'])
def test_a_complying_follower_pushed_toward_a_wall_pushes_back_only_through_its_admittance(
        model, params, where):
    # the object pushes a follower's end 0.4 m toward a wall 0.9 m from its platform centre
    # (a kinematic leader, a stiff grasp), then holds: the ring's force on the follower grows
    # to about 80 N. Bending the reference (the default), that force is cancelled by the
    # admittance, which integrates the wrist force to zero: nothing of the wall reaches the
    # object. In the admittance the follower holds its end against the push with it.
    p = dataclasses.replace(params, comply=dataclasses.replace(params.comply,
                                                               obstacle_force=where))
    ring = Ring()
    wall = Circle(100.9, 0.0, 100.0)            # x = 0.9, locally a straight wall
    ctl = WholeBodyController(model, p)
    q = np.array([0.0, 0.0, math.pi, -0.6, 1.2])   # facing away from the wall
    ctl.reset(q)
    grasp = model.end_effector(q)[:2].copy()
    ref = Reference(grasp.copy(), np.zeros(2), np.zeros(2), math.pi, q[:2] - grasp)
    qd = np.zeros(5)
    for k in range(300):
        if k < 80:
            grasp = grasp + np.array([0.1 * 0.05, 0.0])
        f_wrist = 1500.0 * (grasp - model.end_effector(q)[:2])
        obs = obstacle_force(ring_ranges(q[:3], [wall], ring), ring.bearings, q[2],
                             p.obstacle)
        out = ctl.step(k * 0.05, q, qd, ref, obs.force_world, 0.05, 'comply',
                       f_wrist=f_wrist, closest_range=obs.closest_m)
        qd = out.qd_cmd
        q = q + qd * 0.05
    assert obs.force_world[0] < -60.0                 # pressed toward the wall
    if where == 'reference':
        assert abs(f_wrist[0]) < 2.0                  # the object feels none of it
    else:
        assert f_wrist[0] == pytest.approx(-obs.force_world[0], rel=0.05)
    with pytest.raises(ConfigError, match='comply.obstacle_force'):
        ComplyParams(obstacle_force='wrist')


@pytest.mark.parametrize('corner', [False, True])
def test_a_kinematic_platform_stands_off_a_wall_where_the_last_newtons_balance(
        model, params, corner):
    # docs/team.md, "Where a platform can stand": referenced 0.55 m from a wall (the docking
    # fit's margin, map.inflate_m) the ring's sensors facing it sum to about 80 N, the fuzzy
    # schedule softens the impedance under that force, and the platform stands about 1.04 m
    # out, as for any reference nearer than 1.1 m (body 0.3 m + influence 0.8 m); in a corner
    # the same from each wall. The simulator's cone model (5 rays per sensor), noiseless
    rp = load_robot_params()
    sonar = SonarModel(rp.sonar.count, rp.sonar.fov_rad, rp.sonar.min_range_m,
                       rp.sonar.max_range_m, 0.0, rp.sonar.mount_radius_m)
    none = np.zeros((0, 2))

    def force(q):
        scene = Scene((12.0, 12.0), True, (none, np.zeros(0)), (none, none, np.zeros(0)),
                      (none, none, np.zeros(0)), q[None, :2], np.array([rp.body_radius_m]))
        ranges = sonar_true_ranges(scene, q[None, :3], sonar)[0]
        return obstacle_force(ranges, sonar.bearings(), q[2], params.obstacle)

    stood = []
    for d_ref in (0.55, 0.75, 0.95):
        ctl = WholeBodyController(model, params)
        q = np.array([d_ref, d_ref if corner else 6.0, 0.0, -0.6, 1.2])
        ctl.reset(q)
        ee = model.end_effector(q)[:2].copy()
        ref = Reference(ee, np.zeros(2), np.zeros(2), 0.0, q[:2] - ee)
        qd = np.zeros(5)
        first = force(q)
        for k in range(400):
            obs = force(q)
            qd = ctl.step(k * 0.05, q, qd, ref, obs.force_world, 0.05, 'kinematic',
                          closest_range=obs.closest_m).qd_cmd
            q = q + qd * 0.05
        if d_ref == 0.55:
            assert np.linalg.norm(first.force_world) > 70.0
        assert np.linalg.norm(obs.force_world) < 8.0           # at rest: a few newtons
        stood.append(q[0])
        if corner:
            assert q[1] == pytest.approx(q[0], abs=0.01)
    assert all(1.0 < x < 1.1 for x in stood), stood
    assert max(stood) - min(stood) < 0.05, stood


def test_a_complying_follower_pulled_toward_an_echo_is_braked_along_it(model, params):
    # pulled along +x by the wrist force, an echo ahead (+x): the echo damper brakes the pull
    # along x and leaves y alone (the admittance's motion is part of the reference's)
    def pulled(damper):
        ctl = WholeBodyController(model, params)
        q = np.array([0.0, 0.0, 0.0, -0.6, 1.2])
        ctl.reset(q)
        ee = model.end_effector(q)
        ref = Reference(ee, np.zeros(2), np.zeros(2))
        qd = np.zeros(5)
        for k in range(100):
            out = ctl.step(k * 0.02, q, qd, ref, np.zeros(2), 0.02, 'comply',
                           f_wrist=np.array([10.0, 5.0]), echo_damping=damper)
            qd = out.qd_cmd         # measured as commanded (an ideal velocity-driven robot)
            q = q + qd * 0.02
        return model.end_effector(q) - ee
    free = pulled(None)
    braked = pulled(np.array([[25.0, 0.0], [0.0, 0.0]]))
    assert 0.0 < braked[0] < 0.8 * free[0]
    assert braked[1] == pytest.approx(free[1], rel=0.05)
    with pytest.raises(ValueError, match='echo_damping'):
        WholeBodyController(model, params).step(
            0.0, np.array([0.0, 0.0, 0.0, -0.6, 1.2]), np.zeros(5),
            Reference(np.zeros(2), np.zeros(2), np.zeros(2)), np.zeros(2), 0.02,
            echo_damping=[[np.nan, 0.0], [0.0, 0.0]])


@pytest.mark.parametrize('dt, c', [(0.05, 25.0), (0.02, 100.0)])
def test_the_echo_damper_does_not_feed_back_a_velocity_measured_late(model, params, dt, c):
    # a follower pulled along an echo by its partner (the object a stiff spring to a grasp
    # point moving at 0.2 m/s), its velocity measured two ticks late as odometry is: the
    # damper brakes the motion the controller commands, so the follower moves smoothly.
    # Braking the measured velocity instead swings it at up to the speed limit (RMS
    # acceleration 13-27 m/s2, speed 0.7-0.8 m/s)
    ctl = WholeBodyController(model, params)
    q = np.array([0.0, 0.0, 0.0, -0.6, 1.2])
    ctl.reset(q)
    ee = model.end_effector(q)
    ref = Reference(ee, np.zeros(2), np.zeros(2))
    commanded = [np.zeros(5)] * 3
    speeds = []
    for k in range(int(20.0 / dt)):
        grasp = ee + np.array([0.2 * k * dt, 0.0])
        f_wrist = 300.0 * (grasp - model.end_effector(q))
        out = ctl.step(k * dt, q, commanded[-3], ref, np.zeros(2), dt, 'comply',
                       f_wrist=f_wrist, echo_damping=np.array([[c, 0.0], [0.0, 0.0]]))
        commanded.append(out.qd_cmd)
        q = q + out.qd_cmd * dt
        speeds.append(out.qd_cmd[:2])
    late = np.array(speeds[len(speeds) // 2:])
    acceleration = np.diff(late, axis=0) / dt
    assert np.sqrt(np.mean(np.sum(acceleration ** 2, axis=1))) < 0.5
    np.testing.assert_allclose(late[:, 0], 0.2, atol=0.02)    # it keeps up with the pull
    assert np.linalg.norm(model.end_effector(q) - grasp) < 0.05


def test_force_guard_scale_and_validation():
    g = ForceGuardParams(start_n=20.0, stop_n=40.0)
    pull = np.array([30.0, 0.0])                      # the object pulls the EE toward +x
    assert g.scale(pull, np.array([-0.1, 0.0])) == pytest.approx(0.5)   # moving against it
    assert g.scale(pull, np.array([0.1, 0.0])) == 1.0       # moving with it relieves it
    assert g.scale(np.array([50.0, 0.0]), np.array([-0.1, 0.0])) == 0.0
    assert g.scale(np.array([10.0, 0.0]), np.array([-0.1, 0.0])) == 1.0  # below start_n
    assert ForceGuardParams(enabled=False).scale(np.array([99.0, 0.0]), (-1.0, 0.0)) == 1.0
    with pytest.raises(ConfigError, match='force_guard.stop_n'):
        ForceGuardParams(start_n=30.0, stop_n=30.0)


def test_force_guard_stops_a_leader_pulling_against_the_object(model, params):
    ctl = WholeBodyController(model, params)
    q = np.array([0.0, 0.0, 0.0, -0.6, 1.2])
    ctl.reset(q)
    ee = model.end_effector(q)
    ref = Reference(ee, np.array([-0.2, 0.0]), np.zeros(2))
    free = ctl.step(0.0, q, np.zeros(5), ref, np.zeros(2), 0.02, f_wrist=np.zeros(2))
    held = ctl.step(0.02, q, np.zeros(5), ref, np.zeros(2), 0.02,
                    f_wrist=np.array([45.0, 0.0]))
    assert np.linalg.norm(free.qd_cmd) > 0.1 and ctl.guard_scale == 0.0
    np.testing.assert_array_equal(held.qd_cmd, np.zeros(5))
    # relieving motion is not slowed, nor is a follower (comply) or a missing wrist force
    back = ctl.step(0.04, q, np.zeros(5), ref._replace(xd_d=np.array([0.2, 0.0])),
                    np.zeros(2), 0.02, f_wrist=np.array([45.0, 0.0]))
    assert ctl.guard_scale == 1.0 and back.qd_cmd[0] > 0.1
    with pytest.raises(ValueError, match='f_wrist'):
        ctl.step(0.06, q, np.zeros(5), ref, np.zeros(2), 0.02, f_wrist=np.array([np.nan, 0]))
