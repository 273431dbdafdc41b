# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The ``simulator`` node: the world and the hardware the agents talk to (docs/interfaces.md).

A thin shell around :class:`omni_mm.world.world.World`: it converts commands to core calls,
steps the world (wall-clock paced by ``real_time_factor``, or in lockstep with the agents), and
publishes per robot ``odom``, ``joint_states``, ``wrist_wrench`` (every step), ``sonar`` and
``detections`` (at their rates), plus ``/clock``, ``/sim/world_state`` and ``/sim/markers``.

Run alone: ``ros2 run omni_mm simulator --ros-args -p scenario:=carry_bar_2robots``.
"""

import math
import sys
import time
from typing import Dict, List, Optional, Set

from geometry_msgs.msg import Point, Twist, WrenchStamped
from nav_msgs.msg import Odometry
from omni_mm import msgs
from omni_mm.nodes import conversions as cv
from omni_mm.nodes.agent_params import declare_dataclass
from omni_mm.nodes.cdr import CdrTemplate
from omni_mm.nodes.interfaces import (CLOCK_TOPIC, latched_qos, LOCKSTEP_READER_QOS,
                                      LOCKSTEP_TOPIC, MARKERS_TOPIC, reliable_qos,
                                      WORLD_STATE_TOPIC)
from omni_mm.nodes.lockstep import time_ns
from omni_mm.nodes.runner import run_nodes
from omni_mm.world.lockstep import LockstepBarrier
from omni_mm.world.params import SimulatorParams
from omni_mm.world.world import load_checked_scenario, World
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, LaserScan, TimeReference
from std_msgs.msg import Bool, String
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import Marker, MarkerArray


#: the stamp of a message's header, then the odometry fields the simulator fills
STAMP = ('header.stamp.sec', 'header.stamp.nanosec')
ODOM_FIELDS = ('pose.pose.position.x', 'pose.pose.position.y', 'pose.pose.orientation.z',
               'pose.pose.orientation.w', 'twist.twist.linear.x', 'twist.twist.linear.y',
               'twist.twist.angular.z')


#: wall time one poll callback keeps stepping a free-running world (no lockstep, rtf 0), s
FREE_RUN_SLICE_S = 0.01


def _every(rate_hz: float, step_s: float) -> int:
    """Return the publish period in steps for a rate (0 = every step)."""
    if rate_hz <= 0.0:
        return 1
    return max(1, int(round(1.0 / (rate_hz * step_s))))


class SimulatorNode(Node):
    """ROS 2 shell of the simulated world."""

    def __init__(self, **kwargs) -> None:
        """
        Declare parameters, load the scenario, wire topics, services and the step timer.

        :raises ConfigError: for an invalid parameter
        :raises ScenarioError: for an invalid scenario file
        """
        super().__init__('simulator', **kwargs)
        self.p = declare_dataclass(self, SimulatorParams)
        scenario = load_checked_scenario(self.p.scenario)
        self.world = World(scenario, self.p)
        self.ids = self.world.robot_ids
        self._names = {r.id: cv.joint_names(r.n_arm) for r in self.world.robots}
        self._arm_names = {rid: n[3:] for rid, n in self._names.items()}
        self._every = {k: _every(getattr(self.p, f'{k}_rate_hz'), self.p.step_s)
                       for k in ('sonar', 'detections', 'world_state', 'markers')}
        depth10 = reliable_qos(10)
        depth5 = reliable_qos(5)
        latched = latched_qos()
        self.pub: Dict[str, Dict[str, object]] = {}
        for rid in self.ids:
            ns = f'/{rid}/'
            self.pub[rid] = {
                'odom': self.create_publisher(Odometry, ns + 'odom', depth10),
                'joint_states': self.create_publisher(JointState, ns + 'joint_states', depth10),
                'wrist_wrench': self.create_publisher(WrenchStamped, ns + 'wrist_wrench',
                                                      depth10),
                'sonar': self.create_publisher(LaserScan, ns + 'sonar', depth5),
                'detections': self.create_publisher(String, ns + 'detections', depth5),
            }
            self.create_subscription(Twist, ns + 'cmd_vel',
                                     lambda m, r=rid: self._on_cmd_vel(r, m), depth10)
            self.create_subscription(JointState, ns + 'joint_commands',
                                     lambda m, r=rid: self._on_joint_commands(r, m), depth10)
            self.create_subscription(Bool, ns + 'e_stop',
                                     lambda m, r=rid: self.world.set_estop(r, m.data), latched)
            self.create_service(SetBool, ns + 'grasp',
                                lambda req, res, r=rid: self._on_grasp(r, req, res))
        self._tpl = {r.id: self._templates(r.id) for r in self.world.robots}
        self._clock_template = CdrTemplate(Clock(), ('clock.sec', 'clock.nanosec'))
        self.clock_pub = self.create_publisher(Clock, CLOCK_TOPIC, depth10)
        self.state_pub = self.create_publisher(String, WORLD_STATE_TOPIC, depth10)
        from omni_mm.agent import team_auth
        self.key = team_auth.key_from_environ()   # world states signed with the team's key
        if self.key is None:
            self.get_logger().warning(f'{team_auth.KEY_FILE_ENV} not set: /sim/world_state '
                                      'unsigned (docs/team.md, Trust boundary)')
        self._sign = lambda text: team_auth.signed_world_state(self.key, text)
        self.marker_pub = self.create_publisher(MarkerArray, MARKERS_TOPIC, depth5)
        self.barrier = LockstepBarrier()
        self.create_subscription(TimeReference, LOCKSTEP_TOPIC, self._on_lockstep,
                                 LOCKSTEP_READER_QOS)
        self.create_service(Trigger, '/sim/reset', self._on_reset)
        self.create_service(Trigger, '/sim/pause', self._on_pause)
        self.create_service(Trigger, '/sim/resume', self._on_resume)
        self.paused = self.p.start_paused
        self._rejected_logged: Dict[str, int] = dict.fromkeys(self.ids, 0)
        #: robots whose commands did not come within a round's time-out (a dead or frozen
        #: impedance_control): the rounds go on without waiting for them until they command
        self._silent: Set[str] = set()
        self._open_round()
        # In lockstep the first state waits for the agents' subscriptions (see _tick).
        self._published = not self.p.lockstep
        if self._published:
            self._publish(force_all=True)
        self.timer = self.create_timer(self.p.poll_period_s, self._tick)
        self.get_logger().info(
            f'scenario {scenario.name!r}: {len(self.ids)} robots, {len(scenario.objects)} '
            f'objects; step {self.p.step_s} s, rtf {self.p.real_time_factor}, '
            f'lockstep {self.p.lockstep}')

    # ----------------------------------------------------------------------- lockstep round
    def _open_round(self) -> None:
        self._stamp = cv.to_time(self.world.time_s)
        self._stamp_key = cv.stamp_key(self._stamp)
        self._joint_answered = dict.fromkeys(self.ids, False)
        self._twist_answered = dict.fromkeys(self.ids, False)
        self._stepped = False
        self._round_start = time.monotonic()
        if not hasattr(self, '_next_due'):
            self._next_due = self._round_start

    def _answered(self, rid: str) -> bool:
        if rid in self._silent:     # timed out once: not waited for until it commands again
            return True
        if not self._joint_answered[rid]:
            return False
        return self.world.robot(rid).mode == 'effort' or self._twist_answered[rid]

    def _on_lockstep(self, msg: TimeReference) -> None:
        known = msg.source in self.barrier.next_due_ns
        self.barrier.report(msg.source, time_ns(msg.header.stamp), time_ns(msg.time_ref))
        if not known:
            self.get_logger().info(f'lockstep: {msg.source} takes part '
                                   f'({self.barrier.participants} processes)')
        self._maybe_step()

    def _tick(self) -> None:
        """
        Advance the round when it is due; called by the poll timer and by every answer.

        A round: the state of t_k is out; once every robot's commands stamped t_k came (or the
        round timed out) the world is integrated to t_k+1; once every agent process with work
        due at or before t_k reported it done (or timed out), the state of t_k+1 goes out. The
        integration thus overlaps the agents' ticks of t_k. Free running (no lockstep, real-time
        factor 0) steps for :data:`FREE_RUN_SLICE_S` of wall time per call, so that the poll
        timer's period does not bound the rate.
        """
        if self.p.lockstep or self.p.real_time_factor > 0.0 or not self._published:
            self._round()
            return
        end = time.monotonic() + FREE_RUN_SLICE_S
        while not self.paused and time.monotonic() < end:
            self._round()

    def _round(self) -> None:
        """Take the next step of the round when it is due (see :meth:`_tick`)."""
        if self.paused:
            return
        now = time.monotonic()
        rtf = self.p.real_time_factor
        if not self._published:
            self._start(now)
            return
        late = now - self._round_start >= self.p.lockstep_timeout_s
        if not self._stepped:
            if rtf > 0.0 and now < self._next_due:
                return
            if self.p.lockstep:
                missing = [rid for rid in self.ids if not self._answered(rid)]
                if missing:
                    if not late:
                        return
                    for rid in missing:
                        self.world.count_lockstep_timeout(rid)
                        self._silent.add(rid)
                    self.get_logger().warning(
                        f'lockstep: no answer from {", ".join(missing)} within '
                        f'{self.p.lockstep_timeout_s} s', throttle_duration_sec=5.0)
            self.world.step()
            self._stepped = True
            if rtf > 0.0:
                # Keep pace with the wall clock, but never try to catch up more than one step.
                self._next_due = max(self._next_due + self.p.step_s / rtf, now)
        if self.p.lockstep:
            waiting = self.barrier.waiting(self._stamp_key)
            if waiting:
                if not late:
                    return
                self.barrier.time_out(waiting)
                self.get_logger().warning(
                    f'lockstep: {", ".join(waiting)} did not report t = '
                    f'{self._stamp_key * 1e-9:.3f} s within {self.p.lockstep_timeout_s} s: '
                    'not waited for until it reports again', throttle_duration_sec=5.0)
        self._open_round()
        self._publish()

    def _start(self, now: float) -> None:
        """
        Publish the first state once the agents listen, or after the lockstep time-out.

        Waits for a subscriber on every robot's joint_states (a volatile message sent earlier
        would be lost) and, in lockstep, for ``lockstep_participants`` agent processes.
        """
        subscribed = all(self.pub[rid]['joint_states'].get_subscription_count() > 0
                         for rid in self.ids)
        if self.p.lockstep:
            subscribed = subscribed and \
                self.barrier.participants >= self.p.lockstep_participants
        if subscribed or now - self._round_start >= self.p.lockstep_timeout_s:
            self._published = True
            self._round_start = now
            self._publish(force_all=True)

    # ------------------------------------------------------------------------ commands
    def _log_rejection(self, rid: str, reason: Optional[str]) -> None:
        if reason is None:
            return
        self.get_logger().error(f'{rid}: command rejected, robot holds: {reason}',
                                throttle_duration_sec=2.0)

    def _on_cmd_vel(self, rid: str, msg: Twist) -> None:
        self._log_rejection(rid, self.world.set_cmd_vel(rid, cv.twist_to_array(msg)))
        self._twist_answered[rid] = True
        self._maybe_step()

    def _on_joint_commands(self, rid: str, msg: JointState) -> None:
        try:
            effort = cv.joint_values(msg, 'effort', self._names[rid])
            velocity = None if effort is not None else \
                cv.joint_values(msg, 'velocity', self._arm_names[rid])
        except ValueError as error:
            robot = self.world.robot(rid)
            robot.commands_rejected += 1
            robot.last_rejection = f'joint_commands: {error}'
            self._log_rejection(rid, str(error))
            reason = None
        else:
            reason = self.world.set_joint_command(rid, velocity=velocity, effort=effort)
            self._log_rejection(rid, reason)
        if cv.stamp_key(msg.header.stamp) == self._stamp_key:
            self._joint_answered[rid] = True
        self._silent.discard(rid)
        self._maybe_step()

    def _maybe_step(self) -> None:
        if self.p.lockstep and self.p.real_time_factor == 0.0 and self._published:
            self._tick()

    def _on_grasp(self, rid: str, request, response):
        response.success, response.message = self.world.grasp(rid, bool(request.data))
        self.get_logger().info(f'grasp {rid} {request.data}: {response.message}')
        return response

    def _on_reset(self, request, response):
        self.world.reset()
        self._open_round()
        self._publish(force_all=True)
        response.success, response.message = True, 'world reset to the scenario start'
        return response

    def _on_pause(self, request, response):
        self.paused = True
        response.success, response.message = True, f'paused at {self.world.time_s:.3f} s'
        return response

    def _on_resume(self, request, response):
        self.paused = False
        self._next_due = time.monotonic()
        self._round_start = time.monotonic()
        response.success, response.message = True, f'resumed at {self.world.time_s:.3f} s'
        return response

    # ------------------------------------------------------------------------- publishing
    def _templates(self, rid: str) -> Dict[str, CdrTemplate]:
        """Return the CDR templates of one robot's per-step messages (see omni_mm.nodes.cdr)."""
        zero = cv.to_time(0.0)
        names = self._names[rid]
        sm = self.world.sonar_model
        return {
            'odom': CdrTemplate(cv.odometry_msg(zero, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                                self.p.frame_id, f'{rid}/base_link'),
                                STAMP + ODOM_FIELDS),
            'joint_states': CdrTemplate(cv.joint_state_msg(
                zero, names, [0.0] * len(names), [0.0] * len(names), [0.0] * len(names)),
                STAMP + ('position', 'velocity', 'effort')),
            'wrist_wrench': CdrTemplate(cv.wrench_msg(zero, self.p.frame_id, (0.0, 0.0)),
                                        STAMP + ('wrench.force.x', 'wrench.force.y')),
            'sonar': CdrTemplate(cv.laser_scan_msg(
                zero, f'{rid}/base_link', [0.0] * sm.count, sm.min_range_m,
                sm.max_range_m, self._every['sonar'] * self.p.step_s),
                STAMP + ('ranges',)),
        }

    def _publish(self, force_all: bool = False) -> None:
        """
        Publish the round's state: per robot odom, joint_states, wrist_wrench (every step).

        sonar, detections, world_state and markers go out at their rates, ``/clock`` last. The
        per-step messages are CDR templates filled in place (50 µs -> 1 µs an Odometry); a
        topic nobody subscribes to is not published (a ``--nodes none`` run publishes only
        what the runner reads).
        """
        w, stamp = self.world, self._stamp
        sec, nanosec = stamp.sec, stamp.nanosec
        k = w.step_count
        for robot in w.robots:
            pub, tpl = self.pub[robot.id], self._tpl[robot.id]
            if pub['odom'].get_subscription_count():
                x, y, yaw = robot.q[:3]
                vx, vy, wz = robot.twist_body()
                pub['odom'].publish(tpl['odom'].serialize(
                    sec, nanosec, x, y, math.sin(0.5 * yaw), math.cos(0.5 * yaw), vx, vy, wz))
            if pub['joint_states'].get_subscription_count():
                pub['joint_states'].publish(tpl['joint_states'].serialize(
                    sec, nanosec, (*robot.axles, *robot.q[3:]),
                    (*robot.axle_rates, *robot.qd[3:]), robot.tau))
            if pub['wrist_wrench'].get_subscription_count():
                pub['wrist_wrench'].publish(tpl['wrist_wrench'].serialize(
                    sec, nanosec, robot.f_ee[0], robot.f_ee[1]))
        due = {name: force_all or k % n == 0 for name, n in self._every.items()}
        if due['sonar']:
            ranges = w.sonar()
            for robot, row in zip(w.robots, ranges):
                if self.pub[robot.id]['sonar'].get_subscription_count():
                    self.pub[robot.id]['sonar'].publish(
                        self._tpl[robot.id]['sonar'].serialize(sec, nanosec, row))
            self._last_sonar = ranges
        if due['detections']:
            for rid in self.ids:
                if self.pub[rid]['detections'].get_subscription_count():
                    self.pub[rid]['detections'].publish(String(
                        data=msgs.encode('detections', w.detections(rid))))
        if due['world_state']:
            self.state_pub.publish(String(data=self._sign(msgs.encode(
                'world_state', w.world_state(paused=self.paused)))))
        if due['markers'] and self.p.markers_rate_hz > 0.0 and \
                self.marker_pub.get_subscription_count():
            self.marker_pub.publish(self._markers(stamp))
        # /clock last: an agent answers the step's joint_states before its clock message
        # runs the ticks due at this time (their work overlaps the next integration)
        self.clock_pub.publish(self._clock_template.serialize(sec, nanosec))

    def _markers(self, stamp) -> MarkerArray:
        w, frame = self.world, self.p.frame_id
        out = MarkerArray()
        clear = Marker()
        clear.action = Marker.DELETEALL
        out.markers.append(clear)

        def marker(ns, mid, kind, x, y, yaw, sx, sy, sz, rgba):
            m = Marker()
            m.header.stamp = stamp
            m.header.frame_id = frame
            m.ns, m.id, m.type, m.action = ns, mid, kind, Marker.ADD
            m.pose.position.x, m.pose.position.y = float(x), float(y)
            m.pose.position.z = sz / 2.0
            m.pose.orientation = cv.yaw_to_quaternion(float(yaw))
            m.scale.x, m.scale.y, m.scale.z = float(sx), float(sy), float(sz)
            m.color.r, m.color.g, m.color.b, m.color.a = rgba
            out.markers.append(m)
            return m

        for i, o in enumerate(w.obstacles):
            if o.kind == 'circle':
                marker('obstacles', i, Marker.CYLINDER, *o.center, 0.0, 2 * o.radius,
                       2 * o.radius, 0.5, (0.5, 0.5, 0.5, 1.0))
            else:
                marker('obstacles', i, Marker.CUBE, *o.center, o.yaw, *o.size, 0.5,
                       (0.5, 0.5, 0.5, 1.0))
        g = w.scenario.goal
        marker('goal', 0, Marker.CYLINDER, *g.position, 0.0, 2 * g.tolerance_m,
               2 * g.tolerance_m, 0.01, (0.1, 0.8, 0.1, 0.5))
        for i, b in enumerate(w.bars):
            color = (0.9, 0.6, 0.1, 1.0) if b.lifted else (0.6, 0.4, 0.1, 1.0)
            m = marker('objects', i, Marker.CUBE, b.pose[0], b.pose[1], b.pose[2],
                       b.spec.length_m, self.p.bar_thickness_m, 0.05, color)
            m.pose.position.z = 0.6 if b.lifted else 0.03
        for i, r in enumerate(w.robots):
            marker('robots', i, Marker.CYLINDER, r.q[0], r.q[1], 0.0, 2 * r.radius,
                   2 * r.radius, 0.3, (0.2, 0.4, 0.9, 1.0) if not r.estop else
                   (0.9, 0.1, 0.1, 1.0))
            arm = marker('arms', i, Marker.LINE_STRIP, 0.0, 0.0, 0.0, 0.04, 0.0, 0.0,
                         (0.1, 0.1, 0.1, 1.0))
            arm.pose.position.z = 0.0
            arm.points = [Point(x=float(p[0]), y=float(p[1]), z=0.5) for p in w.arm_points(r.id)]
        ranges = getattr(self, '_last_sonar', None)
        if ranges is not None:
            sm = w.sonar_model
            cones = marker('sonar', 0, Marker.LINE_LIST, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0,
                           (0.9, 0.9, 0.2, 0.6))
            cones.pose.position.z = 0.0
            for r, row in zip(w.robots, ranges):
                for bearing, rng in zip(sm.bearings(), row):
                    d = sm.max_range_m if not math.isfinite(rng) else float(rng)
                    a = r.q[2] + bearing
                    ox = r.q[0] + sm.mount_radius_m * math.cos(a)
                    oy = r.q[1] + sm.mount_radius_m * math.sin(a)
                    for side in (-0.5, 0.5):
                        e = a + side * sm.fov_rad
                        cones.points += [Point(x=ox, y=oy, z=0.2),
                                         Point(x=ox + d * math.cos(e), y=oy + d * math.sin(e),
                                               z=0.2)]
        return out


def main(args: Optional[List[str]] = None) -> int:
    """Run the simulator node; exit code 2 with one ``error:`` line on a bad scenario."""
    return run_nodes(lambda: [SimulatorNode()], args)


if __name__ == '__main__':
    sys.exit(main())
