# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The simulated world and its fixed step: robots, obstacles, bars, sensors, contacts.

:class:`World` is the whole ground truth. :meth:`World.step` advances it by ``step_s`` in
``step_s / physics_dt_s`` sub-steps; in each sub-step, for every robot, a hardware-like actuator
layer turns the active command into joint torques (a velocity servo in kinematic mode, the
commanded efforts in effort mode, a controlled stop on time-out, rejection or e-stop), saturates
them to the actuator limits, and the whole-body dynamics of :mod:`omni_mm.models` integrate them
together with the wrist force of a carried bar (``f_ext = J^T F``). The robots of one arm
variant do this as one batch (:class:`~omni_mm.world.batch.RobotBatch`: their states stacked
as (N, n) arrays, the batched closed forms of the model; a small batch row by row through the
scalar ones). Lifted bars move and are pushed out of the obstacles and walls they meet
(:func:`contacts.resolve_bar`; with ``carried_contacts: pass`` they pass through), the robots'
contacts are resolved, and after the sub-steps both robots' and lifted bars' touches are
counted. Time is the world's own
simulated time; nothing here reads a clock, logs, or imports ROS, so two worlds built from one
scenario and fed the same commands produce the same trajectory.

The parts live in modules of their own: the robots (:mod:`.robot`), the physics of a batch
(:mod:`.batch`), the contacts and their broad phase (:mod:`.contacts`), the sensors
(:mod:`.sensors`), the bars and their grasp points (:mod:`.carrying`) and the scripted events
(:mod:`.events`); :class:`World` steps them in order and holds the commands, grasps and state
that tie them together, which is why this file stays past 600 lines: every method reads or
writes that one shared state of a step.
"""

import math
from typing import Collection, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from omni_mm.world import contacts, events, geometry, sensors
from omni_mm.world.batch import ramp_reference, RobotBatch, ROWWISE_BELOW
from omni_mm.world.carrying import Bar, nearest_grasp_point
from omni_mm.world.params import WorldParams
from omni_mm.world.robot import Robot
from omni_mm.world.scenario import Event, load_scenario, Obstacle, Scenario, ScenarioError

WORLD_STATE_VERSION = 1
DETECTIONS_VERSION = 1


def load_default_robot_params(arm: str):
    """
    Return the project's :class:`omni_mm.models.params.RobotParams` for an arm variant.

    :raises ScenarioError: when the variant has no parameters
    """
    from omni_mm.models import params as model_params
    from omni_mm.resources import config_path
    try:
        if arm == 'two_link':
            return model_params.load_robot_params()
        return model_params.load_robot_params(config_path('robot_3link.yaml'))
    except ValueError as error:
        raise ScenarioError(f'robot parameters for arm {arm!r}: {error}') from None


def load_checked_scenario(path) -> Scenario:
    """
    Load a scenario as the simulator accepts it: schema and geometry, with the robots' body radius.

    ``load_scenario`` without a radius skips the geometric checks; the simulator, the mission
    runner and the mission benchmark all validate through here, so they accept the same files.

    :raises ScenarioError: naming the file, the field and the problem
    """
    return load_scenario(path, body_radius_m=load_default_robot_params('two_link').body_radius_m)


class World:
    """
    The ground truth of one scenario and its fixed step.

    :param scenario: a validated scenario
    :param params: physics, actuation and sensing parameters
    :param robot_params: ``RobotParams`` per arm variant (``'two_link'``, ``'three_link'``);
        missing variants are loaded with :func:`load_default_robot_params`
    """

    def __init__(self, scenario: Scenario, params: WorldParams,
                 robot_params: Optional[Mapping[str, object]] = None) -> None:
        """Build the world at time 0 (see :meth:`reset`)."""
        self.scenario = scenario
        self.params = params
        self._robot_params = dict(robot_params or {})
        self._models: Dict[str, object] = {}
        self.n_sub = int(round(params.step_s / params.physics_dt_s))
        #: skip the contact resolution of a sub-step when no body can touch anything yet
        #: (exact: see :meth:`_contact_budget`); False only to compare in tests
        self.contact_broadphase = True
        #: batches below this size are advanced row by row (:data:`ROWWISE_BELOW`); 0 always
        #: batches, a large number always goes row by row (the tests compare both)
        self.rowwise_below = ROWWISE_BELOW
        self._budget: Optional[Tuple[np.ndarray, np.ndarray, np.ndarray]] = None
        self._bar_budget: Dict[str, Tuple[np.ndarray, float]] = {}   # start pose, gap (m)
        self.reset()

    # ------------------------------------------------------------------ construction / reset
    def _variant(self, arm: str):
        if arm not in self._robot_params:
            self._robot_params[arm] = load_default_robot_params(arm)
        if arm not in self._models:
            from omni_mm.models.mobile_manipulator import MobileManipulator
            self._models[arm] = MobileManipulator.from_params(self._robot_params[arm])
        return self._robot_params[arm], self._models[arm]

    def reset(self) -> None:
        """Return to the scenario's initial state: time 0, counters 0, generator re-seeded."""
        sc = self.scenario
        self.time_s = 0.0
        self.step_count = 0
        self.rng = np.random.default_rng(sc.seed)
        self.robots: List[Robot] = []
        for spec in sc.robots:
            rp, model = self._variant(spec.arm)
            self.robots.append(Robot(spec.id, model, rp, spec.pose, spec.q_arm))
        self.index = {r.id: i for i, r in enumerate(self.robots)}
        # robots of one arm variant share a model and are integrated as one batch
        variants: Dict[str, List[int]] = {}
        for i, spec in enumerate(sc.robots):
            variants.setdefault(spec.arm, []).append(i)
        self._groups = [np.array(rows) for rows in variants.values()]
        self.bars = [Bar(o) for o in sc.objects]
        self.bar_index = {b.id: i for i, b in enumerate(self.bars)}
        self.obstacles: List[Obstacle] = list(sc.obstacles)
        self.events_fired: List[str] = []
        self._lift_times: Dict[str, float] = {}
        self._released: Dict[Tuple[str, str], float] = {}   # (robot, object key) -> time
        self.tracker = contacts.ContactTracker([r.id for r in self.robots])
        rp0 = self.robots[0].params
        son = {f: getattr(rp0.sonar, f) for f in ('count', 'fov_rad', 'min_range_m',
                                                  'max_range_m', 'noise_std_m')}
        son.update(sc.sonar)
        self.sonar_model = sensors.SonarModel(
            count=int(son['count']), fov_rad=float(son['fov_rad']),
            min_range_m=float(son['min_range_m']), max_range_m=float(son['max_range_m']),
            noise_std_m=float(son['noise_std_m']),
            mount_radius_m=float(rp0.sonar.mount_radius_m),
            rays_per_sensor=self.params.sonar_rays_per_sensor)
        det = {'range_m': rp0.detector.range_m, 'fov_rad': rp0.detector.fov_rad}
        det.update(sc.detector)
        self.detector_model = sensors.DetectorModel(float(det['range_m']), float(det['fov_rad']))
        self._rebuild_static()
        self._contacts_update()

    @property
    def robot_ids(self) -> List[str]:
        """Return the robot ids in scenario order."""
        return [r.id for r in self.robots]

    def robot(self, rid: str) -> Robot:
        """
        Return a robot by id.

        :raises KeyError: for an unknown id
        """
        return self.robots[self.index[rid]]

    # ------------------------------------------------------------------------------ shapes
    def _rebuild_static(self) -> None:
        """Stack obstacles and floor bars into the arrays used by contacts and sensors."""
        circ = [o for o in self.obstacles if o.kind == 'circle']
        box = [o for o in self.obstacles if o.kind == 'box']
        self._circles = (np.array([o.center for o in circ], dtype=float).reshape(-1, 2),
                         np.array([o.radius for o in circ], dtype=float))
        self._obstacle_boxes = (np.array([o.center for o in box], dtype=float).reshape(-1, 2),
                                np.array([o.size for o in box], dtype=float).reshape(-1, 2) / 2,
                                np.array([o.yaw for o in box], dtype=float))
        self._shape_keys_base = ([f'obstacle:{o.id}' for o in circ]
                                 + [f'obstacle:{o.id}' for o in box])
        self._update_bar_boxes()

    def _update_bar_boxes(self) -> None:
        floor = [b for b in self.bars if not b.lifted]
        t = self.params.bar_thickness_m
        bc = np.array([b.pose[:2] for b in floor], dtype=float).reshape(-1, 2)
        bh = np.array([[b.spec.length_m / 2.0, t / 2.0] for b in floor]).reshape(-1, 2)
        by = np.array([b.pose[2] for b in floor], dtype=float)
        ob = self._obstacle_boxes
        self._boxes = (np.vstack([ob[0], bc]), np.vstack([ob[1], bh]), np.concatenate([ob[2], by]))
        self._shape_keys = (self._shape_keys_base + [f'object:{b.id}' for b in floor]
                            + (['wall:left', 'wall:right', 'wall:bottom', 'wall:top']
                               if self.scenario.walls else []))
        self._clearance_mask = np.array([not k.startswith('object:') for k in self._shape_keys],
                                        dtype=bool)
        self._distance_cache = None

    def _static_distances(self, pos: np.ndarray) -> np.ndarray:
        """
        Return :func:`contacts.static_distances` at ``pos`` (signed distances, no normals).

        The end of a step and the start of the next ask at the same positions (the contact
        update, then the broad phase): the last answer is kept until the positions or the
        shapes change (:meth:`_update_bar_boxes` drops it).
        """
        key = pos.tobytes()
        if self._distance_cache is not None and self._distance_cache[0] == key:
            return self._distance_cache[1]
        d, _ = contacts.static_distances(pos, self._circles, self._boxes, self.scenario.size_m,
                                         self.scenario.walls)
        self._distance_cache = (key, d)
        return d

    def scene(self) -> sensors.Scene:
        """Return the shapes the sensors see now."""
        return sensors.Scene(
            size=self.scenario.size_m, walls=self.scenario.walls, circles=self._circles,
            boxes=self._boxes, occluder_boxes=self._obstacle_boxes,
            robot_centers=np.array([r.q[:2] for r in self.robots]),
            robot_radii=np.array([r.radius for r in self.robots]))

    # ---------------------------------------------------------------------------- commands
    def _over(self, value: float, limit: float) -> bool:
        return abs(value) > limit * (1.0 + self.params.limit_tolerance)

    def _reject(self, robot: Robot, reason: str) -> str:
        robot.commands_rejected += 1
        robot.last_rejection = reason
        # The robot holds: a rejected command replaces the active one by a stop.
        if robot.mode == 'effort':
            robot.ref = robot.qd.copy()
        robot.mode = 'kinematic'
        robot.twist_cmd = np.zeros(3)
        robot.arm_cmd = np.zeros(robot.n_arm)
        robot.twist_time = robot.joint_time = self.time_s
        return reason

    def set_cmd_vel(self, rid: str, twist: Sequence[float]) -> Optional[str]:
        """
        Take a platform velocity command (vx, vy, wz) in ``base_link``, received now.

        :returns: ``None`` when accepted, else why it was rejected (the robot then holds)
        """
        robot = self.robot(rid)
        v = np.asarray(twist, dtype=float)
        lim = robot.limits
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            return self._reject(robot, f'cmd_vel: not finite: {v.tolist()}')
        if self._over(math.hypot(v[0], v[1]), lim.max_platform_speed_mps):
            return self._reject(robot, f'cmd_vel: speed {math.hypot(v[0], v[1]):.3f} m/s '
                                       f'> {lim.max_platform_speed_mps}')
        if self._over(v[2], lim.max_yaw_rate_radps):
            return self._reject(robot, f'cmd_vel: yaw rate {v[2]:.3f} rad/s '
                                       f'> {lim.max_yaw_rate_radps}')
        if robot.mode == 'effort':
            robot.ref = robot.qd.copy()
            robot.mode = 'kinematic'
        robot.twist_cmd = v
        robot.twist_time = self.time_s
        return None

    def set_joint_command(self, rid: str, velocity: Optional[Sequence[float]] = None,
                          effort: Optional[Sequence[float]] = None) -> Optional[str]:
        """
        Take a joint command received now: arm joint rates (kinematic) or all efforts.

        :param velocity: ``joint_1..n`` rates, rad/s (kinematic mode)
        :param effort: ``axle_1..3, joint_1..n`` torques, N m (effort mode)
        :returns: ``None`` when accepted, else why it was rejected (the robot then holds)
        """
        robot = self.robot(rid)
        lim = robot.limits
        if effort is not None and len(effort):
            e = np.asarray(effort, dtype=float)
            if e.shape != (robot.n_dof,):
                return self._reject(robot, f'joint_commands: {e.size} efforts, expected '
                                           f'{robot.n_dof}')
            if not np.all(np.isfinite(e)):
                return self._reject(robot, f'joint_commands: effort not finite: {e.tolist()}')
            for k, val in enumerate(e):
                limit = lim.max_axle_torque_nm if k < 3 else lim.max_joint_torque_nm
                if self._over(val, limit):
                    return self._reject(robot, f'joint_commands: effort[{k}] {val:.3f} N m '
                                               f'> {limit}')
            robot.mode = 'effort'
            robot.effort_cmd = e
            robot.joint_time = self.time_s
            return None
        v = np.zeros(robot.n_arm) if velocity is None else np.asarray(velocity, dtype=float)
        if v.shape != (robot.n_arm,):
            return self._reject(robot, f'joint_commands: {v.size} velocities, expected '
                                       f'{robot.n_arm}')
        if not np.all(np.isfinite(v)):
            return self._reject(robot, f'joint_commands: velocity not finite: {v.tolist()}')
        for k, val in enumerate(v):
            if self._over(val, lim.max_joint_speed_radps):
                return self._reject(robot, f'joint_commands: velocity[{k}] {val:.3f} rad/s '
                                           f'> {lim.max_joint_speed_radps}')
        if robot.mode == 'effort':
            robot.ref = robot.qd.copy()
            robot.mode = 'kinematic'
        robot.arm_cmd = v
        robot.joint_time = self.time_s
        return None

    def set_estop(self, rid: str, active: bool) -> None:
        """Set a robot's e-stop: while true it is brought to a stop whatever it is commanded."""
        robot = self.robot(rid)
        if active and not robot.estop and robot.mode == 'effort':
            robot.ref = robot.qd.copy()
        robot.estop = bool(active)

    def count_lockstep_timeout(self, rid: str) -> None:
        """Count a lockstep round that went ahead without this robot's answer (node layer)."""
        self.robot(rid).lockstep_timeouts += 1

    # ----------------------------------------------------------------------------- grasping
    def grasp(self, rid: str, attach: bool) -> Tuple[bool, str]:
        """
        Attach the end effector to the nearest free grasp point in reach, or release.

        :returns: ``(success, message)``; the message says why a request is refused
        """
        robot = self.robot(rid)
        if not attach:
            if robot.grasp is None:
                return False, f'{rid} is not grasping anything'
            bar_id, k = robot.grasp
            self._release(robot)
            return True, f'{rid} released {bar_id} point {k}'
        if robot.grasp is not None:
            # idempotent: an agent that lost its state (a respawned node) asks again and
            # learns that it holds the object
            return True, f'{rid} already grasps {robot.grasp[0]} point {robot.grasp[1]}'
        if robot.estop:
            return False, f'{rid} is e-stopped'
        best, best_d, nearest_taken = nearest_grasp_point(self.bars, robot.ee())
        tol = self.params.grasp_tolerance_m
        if best is None or best_d > tol:
            why = (f'nearest free grasp point is {best_d:.3f} m from the end effector '
                   f'(tolerance {tol} m)') if best is not None else 'no free grasp point'
            if nearest_taken <= tol:
                why += '; the point in reach is taken'
            return False, why
        bar, k = best
        bar.holders[k] = rid
        robot.grasp = (bar.id, k)
        was = bar.lifted
        bar.update_lift()
        if bar.lifted and not was:
            self._lift_times[bar.id] = self.time_s
            self._update_bar_boxes()
        return True, (f'{rid} grasped {bar.id} point {k} ({bar.holder_count()}/'
                      f'{len(bar.holders)} carriers{", lifted" if bar.lifted else ""})')

    def _release(self, robot: Robot) -> None:
        bar = self.bars[self.bar_index[robot.grasp[0]]]
        bar.holders[robot.grasp[1]] = None
        self._released[(robot.id, f'object:{bar.id}')] = self.time_s
        robot.grasp = None
        robot.f_ee = np.zeros(2)
        was = bar.lifted
        bar.update_lift()
        if was and not bar.lifted:
            self._update_bar_boxes()
            # the bar lands where it was held: touching a carrier's footprint is not a
            # collision of that carrier (it did not move into the bar)
            self._contacts_update(extra={(r.id, f'object:{bar.id}') for r in self.robots})

    # ---------------------------------------------------------------------------- actuation
    def _targets(self, robot: Robot) -> Tuple[Optional[np.ndarray], bool]:
        """Return (desired generalized velocity or None for effort mode, stopping)."""
        p = self.params
        now = self.time_s
        stale_twist = robot.twist_time is not None and now - robot.twist_time > p.cmd_timeout_s
        stale_joint = robot.joint_time is not None and now - robot.joint_time > p.cmd_timeout_s
        effort = robot.mode == 'effort'
        timed_out = stale_joint if effort else (stale_twist or stale_joint)
        if timed_out and not robot.timed_out:
            robot.command_timeouts += 1
            if effort:
                robot.ref = robot.qd.copy()
        robot.timed_out = timed_out
        if robot.estop or (effort and timed_out):
            return np.zeros(robot.n_dof), True
        if effort:
            return None, False
        des = np.zeros(robot.n_dof)
        if not stale_twist:
            c, s = math.cos(robot.q[2]), math.sin(robot.q[2])
            vx, vy, wz = robot.twist_cmd
            des[:3] = (c * vx - s * vy, s * vx + c * vy, wz)
        if not stale_joint:
            des[3:] = robot.arm_cmd
        return des, stale_twist or stale_joint

    def _ramp(self, robot: Robot, des: np.ndarray, dt: float) -> List[float]:
        """Rate-limit the servo reference toward ``des``; return the reference acceleration."""
        ref, acc = ramp_reference(self.params, robot.ref.tolist(), des.tolist(), dt)
        robot.ref = np.array(ref)
        return acc

    def _servo(self, robot: Robot, ref_acc: Sequence[float]) -> np.ndarray:
        """Computed-torque velocity servo: tau = B^-1 (M (K e + a_ref) + n + D qd)."""
        p = self.params
        gains = (p.servo_gain_platform_per_s,) * 3 + (p.servo_gain_arm_per_s,) * robot.n_arm
        qdd = [k * (r - v) + a for k, r, v, a in
               zip(gains, robot.ref.tolist(), robot.qd.tolist(), ref_acc)]
        return robot.model.inverse_dynamics(robot.q, robot.qd, qdd)

    def _saturate(self, robot: Robot, tau: np.ndarray) -> np.ndarray:
        axle, joint = robot.limits.max_axle_torque_nm, robot.limits.max_joint_torque_nm
        t = tau.tolist()
        return np.array([min(max(v, -axle), axle) for v in t[:3]]
                        + [min(max(v, -joint), joint) for v in t[3:]])

    # --------------------------------------------------------------------------------- step
    def step(self) -> None:
        """Advance the world by ``step_s`` (``n_sub`` physics sub-steps)."""
        self._fire_events()
        p = self.params
        dt = p.physics_dt_s
        targets = [self._targets(r) for r in self.robots]
        start = np.array([r.q[:2] for r in self.robots])
        self._budget = self._contact_budget(start) if self.contact_broadphase else None
        self._bar_budget = {
            bar.id: (bar.pose.copy(), contacts.bar_gap(
                bar.pose, bar.spec.length_m, 0.5 * p.bar_thickness_m, self._circles,
                self._boxes, self.scenario.size_m, self.scenario.walls,
                self._clearance_mask) - 1e-9)
            for bar in self.bars if bar.lifted and self.contact_broadphase}
        batches = [RobotBatch(self, rows, targets) for rows in self._groups]
        for _ in range(self.n_sub):
            self._substep(batches, dt)
        for batch in batches:
            batch.scatter()
        end = np.array([r.q[:2] for r in self.robots])
        for r, d in zip(self.robots, np.linalg.norm(end - start, axis=1)):
            r.distance_m += float(d)
            r.q[2] = float(geometry.wrap_angle(r.q[2]))
        self.time_s = (self.step_count + 1) * p.step_s
        self.step_count += 1
        self._contacts_update()
        self._object_contacts_update()
        self._check_grasps()
        self._check_delivery()

    def _substep(self, batches: Sequence[RobotBatch], dt: float) -> None:
        """
        Advance every robot and lifted bar by one physics step ``dt``.

        The bars first, under the grasp springs of the holders' state at the start of the
        sub-step; then each batch of robots (one arm variant): the rate-limited reference,
        the computed-torque servo (or the commanded efforts), saturation and the integration
        of all its robots at once, with the wrist forces held over the sub-step; then the
        contacts of all robots.
        """
        p = self.params
        forces: Dict[str, np.ndarray] = {}
        held = [bar for bar in self.bars if bar.holder_count()]
        if held:
            ee: Dict[str, np.ndarray] = {}
            ee_vel: Dict[str, np.ndarray] = {}
            for batch in batches:
                batch.end_effectors(ee, ee_vel)
            for bar in held:
                f = bar.spring_forces(ee, ee_vel, p.grasp_stiffness_npm, p.grasp_damping_nspm)
                forces.update(f)
                bar.integrate(f, dt, p.object_damping_nspm)
                if bar.lifted and p.carried_contacts == 'stop' and \
                        not self._bar_clear(bar):
                    contacts.resolve_bar(bar.pose, bar.vel, bar.spec.length_m,
                                         0.5 * p.bar_thickness_m, bar.spec.mass_kg,
                                         bar.inertia, self._circles, self._boxes,
                                         self.scenario.size_m, self.scenario.walls,
                                         self._clearance_mask)
        for batch in batches:
            batch.advance(dt, forces)
        if len(batches) == 1:
            pos = batches[0].q[:, :2]
        else:
            pos = np.empty((len(self.robots), 2))
            for batch in batches:
                pos[batch.rows] = batch.q[:, :2]
        if self._budget is not None and contacts.contact_free(self._budget, pos):
            return
        pos = pos.copy()
        vel = np.empty((len(self.robots), 2))
        for batch in batches:
            vel[batch.rows] = batch.qd[:, :2]
        radii = np.array([r.radius for r in self.robots])
        contacts.resolve(pos, vel, radii, self._circles, self._boxes, self.scenario.size_m,
                         self.scenario.walls)
        for batch in batches:
            batch.q[:, :2] = pos[batch.rows]
            batch.qd[:, :2] = vel[batch.rows]

    def _bar_clear(self, bar) -> bool:
        """Return whether a lifted bar moved less this step than its gap at the start."""
        if bar.id not in self._bar_budget:
            return False
        start, gap = self._bar_budget[bar.id]
        moved = float(np.linalg.norm(bar.pose[:2] - start[:2])) + 0.5 * bar.spec.length_m * \
            abs(float(geometry.wrap_angle(bar.pose[2] - start[2])))
        return moved < gap

    def _contact_budget(self, start: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return :func:`contacts.contact_budget` of the robots at ``start`` (R, 2)."""
        radii = np.array([r.radius for r in self.robots])
        return contacts.contact_budget(start, radii, self._static_distances(start))

    def _contacts_update(self, extra: Collection[Tuple[str, str]] = ()) -> None:
        # a robot's contact with the bar it holds is handling, not a collision
        uncounted = {(r.id, f'object:{r.grasp[0]}') for r in self.robots
                     if r.grasp is not None} | set(extra)
        # and so is a touch of the bar it let go within release_grace_s (stepping back)
        uncounted |= {pair for pair, t in self._released.items()
                      if self.time_s - t <= self.params.release_grace_s}
        pos = np.array([r.q[:2] for r in self.robots])
        radii = np.array([r.radius for r in self.robots])
        self.tracker.update(pos, radii, self._shape_keys, self._circles, self._boxes,
                            self.scenario.size_m, self.scenario.walls,
                            self.params.contact_slop_m, self._clearance_mask, uncounted,
                            distances=self._static_distances(pos))

    def _lifted_axes(self) -> Dict[str, Tuple[np.ndarray, np.ndarray]]:
        """Return the two ends of each lifted bar's axis, by bar id."""
        return {bar.id: contacts.bar_ends(bar.pose, bar.spec.length_m)
                for bar in self.bars if bar.lifted}

    def _object_contacts_update(self) -> None:
        # a carried bar's touches of obstacles and walls are counted (resolved in the
        # sub-steps unless carried_contacts is pass)
        self.tracker.update_objects(self._lifted_axes(), 0.5 * self.params.bar_thickness_m,
                                    self._shape_keys, self._circles, self._boxes,
                                    self.scenario.size_m, self.scenario.walls,
                                    self.params.contact_slop_m, self._clearance_mask)

    def _check_grasps(self) -> None:
        for robot in self.robots:
            if robot.grasp is None:
                continue
            bar = self.bars[self.bar_index[robot.grasp[0]]]
            gap = float(np.linalg.norm(bar.grasp_points()[robot.grasp[1]] - robot.ee()))
            if gap > self.params.grasp_break_m:
                robot.grasps_lost += 1
                self._release(robot)

    def _check_delivery(self) -> None:
        goal = np.asarray(self.scenario.goal.position)
        for bar in self.bars:
            if not bar.delivered and \
                    np.linalg.norm(bar.pose[:2] - goal) <= self.scenario.goal.tolerance_m:
                bar.delivered = True
                bar.delivery_time_s = self.time_s

    # ------------------------------------------------------------------------------- events
    def _fire_events(self) -> None:
        for ev in self.scenario.events:
            if ev.id not in self.events_fired and events.due(ev, self.time_s, self._lift_times) \
                    and self._apply_event(ev):
                self.events_fired.append(ev.id)

    def _apply_event(self, ev: Event) -> bool:
        """Apply a due event; return whether it happened (see :func:`events.in_the_way`)."""
        if ev.action == 'remove_obstacle':
            self.obstacles = [o for o in self.obstacles if o.id != ev.target]
        else:
            rel = ev.relative_to_object
            ob = events.placed(ev, None if rel is None else self.bars[self.bar_index[rel]].pose,
                               self.scenario.goal.position)
            if events.in_the_way(ob, [(r.q[:2], r.radius) for r in self.robots],
                                 self._lifted_axes().values(), self.params.event_clearance_m,
                                 0.5 * self.params.bar_thickness_m):
                return False
            self.obstacles.append(ob)
        self._rebuild_static()
        return True

    def arm_points(self, rid: str) -> np.ndarray:
        """Return the platform centre, the arm joints and the end effector, shape (n+2, 2)."""
        robot = self.robot(rid)
        lengths = (robot.model.arm_offset,) + tuple(robot.model.arm.lengths)
        angles = np.cumsum(robot.q[2:])
        steps = np.array(lengths)[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        return np.vstack([robot.q[:2], robot.q[:2] + np.cumsum(steps, axis=0)])

    # ------------------------------------------------------------------------------ sensors
    def sonar(self) -> np.ndarray:
        """Return the noisy sonar ring of every robot, shape (R, count), advancing the noise."""
        poses = np.array([r.q[:3] for r in self.robots])
        sm = self.sonar_model
        noise = sensors.sonar_noise((len(poses), sm.count), sm, self.rng)
        # a hit farther than this reads beyond max_range_m whatever its noise: inf
        cutoff = sm.max_range_m - float(noise.min())
        true = sensors.sonar_true_ranges(self.scene(), poses, sm, cutoff_m=cutoff)
        return sensors.sonar_readings(true, sm, None, noise=noise)

    def detections(self, rid: str) -> dict:
        """Return the ``detections`` payload of one robot (objects its detector sees)."""
        robot = self.robot(rid)
        cands = []
        for bar in self.bars:
            pts = bar.grasp_points()
            cands.append({'center': bar.pose[:2], 'grasp_points': pts, 'bar': bar})
        seen = sensors.detect_objects(self.scene(), robot.q[:3], cands, self.detector_model)
        objects = []
        for c in seen:
            bar = c['bar']
            objects.append({
                'id': bar.id, 'pose': [float(v) for v in bar.pose],
                'length_m': bar.spec.length_m, 'carriers': bar.spec.carriers,
                'lifted': bar.lifted,
                'grasp_points': [[float(p[0]), float(p[1])] for p in c['grasp_points']],
                'taken': [h is not None for h in bar.holders],
                'mine': [h == rid for h in bar.holders]})
        return {'version': DETECTIONS_VERSION, 'stamp_s': self.time_s, 'robot': rid,
                'frame_id': 'map', 'objects': objects}

    # -------------------------------------------------------------------------- world state
    def world_state(self, paused: bool = False) -> dict:
        """
        Return the ground truth as the ``world_state`` payload (msg_schemas).

        :param paused: whether the simulator (node layer) is paused, reported as is
        """
        robots = []
        for r in self.robots:
            robots.append({
                'id': r.id, 'pose': [float(v) for v in r.q[:3]],
                'twist': [float(v) for v in r.twist_body()],
                'q_arm': [float(v) for v in r.q[3:]], 'qd_arm': [float(v) for v in r.qd[3:]],
                'ee': [float(v) for v in r.ee()], 'mode': r.mode,
                'wrist_force': [float(v) for v in r.f_ee],
                'collisions': self.tracker.collisions[r.id],
                'touching': self.tracker.touching(r.id),
                'min_clearance_m': _finite_or_none(self.tracker.min_clearance[r.id]),
                'distance_m': r.distance_m,
                'grasping': None if r.grasp is None else {'object': r.grasp[0],
                                                          'point': r.grasp[1]},
                'grasps_lost': r.grasps_lost, 'estop': r.estop,
                'commands_rejected': r.commands_rejected, 'last_rejection': r.last_rejection,
                'command_timeouts': r.command_timeouts, 'timed_out': r.timed_out,
                'lockstep_timeouts': r.lockstep_timeouts})
        sm = self.sonar_model
        return {
            'version': WORLD_STATE_VERSION, 'scenario': self.scenario.name,
            'stamp_s': self.time_s, 'step': self.step_count, 'paused': paused,
            'time_limit_s': self.scenario.time_limit_s,
            'goal': {'position': list(self.scenario.goal.position),
                     'tolerance_m': self.scenario.goal.tolerance_m},
            'robots': robots,
            'objects': [dict(b.to_dict(), collisions=self.tracker.object_collisions.get(b.id, 0),
                             touching=self.tracker.object_touching(b.id)) for b in self.bars],
            'all_delivered': bool(self.bars) and all(b.delivered for b in self.bars),
            'obstacles': [o.to_dict() for o in self.obstacles],
            'events_fired': list(self.events_fired),
            'sonar': {'count': sm.count, 'fov_rad': sm.fov_rad, 'min_range_m': sm.min_range_m,
                      'max_range_m': sm.max_range_m, 'noise_std_m': sm.noise_std_m,
                      'mount_radius_m': sm.mount_radius_m},
            'detector': {'range_m': self.detector_model.range_m,
                         'fov_rad': self.detector_model.fov_rad},
        }


def _finite_or_none(v: float) -> Optional[float]:
    return float(v) if math.isfinite(v) else None
