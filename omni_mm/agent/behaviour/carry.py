# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
Carrying as the leader: the team's way to the delivery goal, and when the leader is blocked.

The leader's platform heads for its place at the goal (:mod:`.docking`) along a planned way,
the partners complying. Its sub-states (flags of the memory, reported in ``reason``):

- *leading*: along the planned way to the goal (around its own team, ``around_team``, once
  a way back along the object at an angle found no room to swing, :meth:`CarryState._around_team`);
- *lead-out* (``lead_out``): a new leader first leads the team straight away from its partners
  (:meth:`CarryState._lead_out_point`), then hands the lead back (``handing_back``: holds);
- *swinging* (``swinging``): its way goes back along the object at an angle: it swings the
  team about the far end toward it (:meth:`CarryState._swing`);
- *holding* (``carry_backward``): its way goes back through its partners: it holds and
  reports blocked (``carry_stalled``), the lead changes hands;
- *straddle pull-out* (``straddling``): its way would drag the object across an echo: it pulls
  straight out first (:meth:`CarryState._straddle`);
- *parked* / *docking stalled*: at its place, or steering onto the goal, without the object
  coming to the goal: blocked.

:func:`transport` holds the transitions of both carriers (role switch, release, object lost).
"""

import math
from typing import Optional, Tuple

import numpy as np
from omni_mm.agent.behaviour import geometry as geo
from omni_mm.agent.behaviour.interface import Assignment, ReferenceOut
from omni_mm.agent.behaviour.memory import LeadMemory
from omni_mm.agent.behaviour.state import State, Tick
from omni_mm.agent.perception import PerceptionSnapshot

#: a swinging leader's way must turn by this much (cosine to the partners' side) per
#: motion.progress_window_s, or the swing stops (CarryState._swing)
SWING_MIN_PROGRESS = 0.02
#: a leader that pulled the team out for the object's sake leads along its way again
#: only when the way is clear this many times carry.straddle_check_m ahead
STRADDLE_HYSTERESIS = 1.5


class CarryState(State):
    """The carrying leader (or a lone carrier)."""

    name = 'carry'

    def __init__(self, machine) -> None:
        """Belong to ``machine``, with an empty lead."""
        super().__init__(machine)
        #: the lead's sub-state and what it keeps, new on every entry
        self.lead = LeadMemory()

    def enter(self, t: float, prev: str) -> None:
        """Begin a new lead."""
        self.lead = LeadMemory()
        self.lead.dock_progress.reset(t)

    def step(self, t: float, tick: Tick) -> None:
        """Check the progress (a carrying leader does not start an avoidance)."""
        self.bm.states['avoid']._check_progress(t, tick.percept)

    def base_target(self, percept: PerceptionSnapshot,
                    assignment: Optional[Assignment]) -> Optional[np.ndarray]:
        """Return the leader's place at the (docking) goal."""
        return self.bm._carry_target(percept, assignment)

    def reference(self, t: float, tick: Tick) -> ReferenceOut:
        """Return the leader's reference: lead, lead out, swing, pull out, or hold."""
        m, p = self.m, self.params
        percept = tick.percept
        mode = p.control_mode
        ee = np.array(percept.ee)
        base_target = self.bm._base_target(percept, tick.assignment)
        if base_target is None:
            return ReferenceOut(mode=mode, x_d=(float(ee[0]), float(ee[1])), theta_d=m.theta_d)
        return self._lead(t, percept, tick.assignment, base_target, mode)

    def _lead(self, t: float, percept: PerceptionSnapshot, assignment: Optional[Assignment],
              base_target: np.ndarray, mode: str) -> ReferenceOut:
        m, p = self.m, self.params
        lead = self.lead
        pos = np.array(percept.pose[:2])
        speed = p.carry.speed_mps
        # the leader: a planned way to the goal for its platform, the arm placement
        # turning with the object (formation), slow near echoes
        m.theta_d = self.bm._formation_theta(percept)
        back = self._partners_side(percept)
        # at its place with the transport still on (the object short of the goal:
        # the team arrived askew) for twice the progress window: blocked, the lead
        # changes hands (the team's progress is the negotiation's: it releases at
        # the goal)
        window = 2.0 * p.motion.progress_window_s
        if float(np.linalg.norm(base_target - pos)) > 2.0 * p.goal_tolerance_m:
            lead.parked_since_s = None
        elif lead.parked_since_s is None:
            lead.parked_since_s = t
        lead.carry_stalled = lead.parked_since_s is not None and \
            t - lead.parked_since_s > window
        if lead.carry_stalled:
            m.reason = 'at its place but the object is not at the goal: blocked'
        goal = self.bm._delivery_goal(assignment)
        to_goal_m = math.inf if m.object_centre is None or goal is None else float(
            np.linalg.norm(np.array(m.object_centre) - goal))
        # steering onto the goal, the object itself must come closer to it. Near a
        # wall the steer place turns to fit (see _fitting_offset) and the leader can
        # rest there, or press toward it, with the far end still off the line: a
        # trailer is not backed into place, the partner at the other end leads
        # instead (the "parked" test above misses this: the turned place jumps by
        # 15-degree steps, and a pressed leader never reaches it)
        if to_goal_m <= p.dock.radius_m:
            lead.dock_progress.update(t, to_goal_m, p.motion.min_progress_m)
            if lead.dock_progress.stalled(t, window):
                lead.carry_stalled = True
                m.reason = (f'steering: the object came no closer to the goal for '
                            f'{window:g} s: blocked')
        else:
            lead.dock_progress.reset(t)
        if lead.lead_out_pending and (math.isinf(to_goal_m) or to_goal_m <= p.lead_out.distance_m):
            # close to the goal, leading away would undo the transport: the new
            # leader goes for the goal at once
            lead.lead_out_pending = False
        if lead.lead_out_pending and back is not None:
            out = self._lead_out_point(pos, back)
            lead.lead_out, lead.lead_out_pending = (float(out[0]), float(out[1])), False
            lead.led_out = True
            lead.lead_out_progress.reset(t)
            m.reason = f'new leader: out {p.lead_out.distance_m} m away from the partners first'
        if lead.lead_out is not None:
            left = float(np.linalg.norm(np.array(lead.lead_out) - pos))
            lead.lead_out_progress.update(t, left, p.motion.min_progress_m)
            if left <= p.approach.standoff_reached_m:
                lead.lead_out = None
                lead.handing_back = True
            elif lead.lead_out_progress.stalled(t, p.motion.progress_window_s):
                # the way out is blocked (a wall, the world's edge: the point 3 m out
                # may lie beyond it): the lead-out ends and the leader plans to the
                # goal. Before, nothing ended it and no blocked was reported: the team
                # stood for the rest of the run (leader_blocked, 5 seeds of 18)
                lead.lead_out = None
                lead.handing_back = True
                m.reason = 'the way out is blocked: leading to the goal'
        if lead.lead_out is not None:
            goal = self.bm._via(t, pos, np.array(lead.lead_out)) if p.carry.plan \
                else np.array(lead.lead_out)
            return self.bm._track_base(t, percept, goal, speed * self.bm._speed_ratio(percept),
                                       mode, base_target)
        if lead.handing_back:
            lead.carry_stalled = True
            m.reason = 'led the team out: the lead goes back to the partner'
            m.base_ref = pos.copy()
            return self.bm._track_base(t, percept, pos, 0.0, mode, base_target)
        # close to the goal the way is the short straight steer (a grid path's first
        # step, 45-degree quantised, read as going back through the partners)
        docking = to_goal_m <= p.dock.radius_m
        # (built when the keeper replans, once a second: it is a grid mask)
        band = (lambda: self._team_band(percept, back)) \
            if lead.around_team and back is not None else None
        goal = self.bm._via(t, pos, base_target, band) if p.carry.plan and not docking \
            else base_target
        way = goal - pos
        far = float(np.linalg.norm(base_target - pos)) > p.motion.slow_down_m
        # with hysteresis (0.3 in cosine): a way grazing the threshold must not make
        # the leader stop and go tick by tick
        limit = p.carry.back_cos - (0.3 if lead.carry_backward else 0.0)
        lead.carry_backward = bool(
            far and back is not None
            and float(np.linalg.norm(way)) > 1e-6 and float(geo.unit(way) @ back) > limit)
        # (not while docking: the steer line there is the trailer's own way in)
        swing = self._swing(t, percept, way, back) if lead.carry_backward and \
            not docking else None
        lead.swinging = swing is not None
        if swing is not None:
            m.reason = 'the way goes back along the object at an angle: swinging ' \
                'the team about its far end toward it'
            return self.bm._track_base(t, percept, swing,
                                       speed * self.bm._speed_ratio(percept), mode,
                                       base_target)
        # (a pair only, as the straddle check: not measured with a middle carrier)
        if lead.carry_backward and not docking and not lead.around_team and \
                assignment is not None and len(assignment.partners) == 1 and \
                self._around_team(way, back):
            goal = self.bm._via(t, pos, base_target, self._team_band(percept, back))
            way = goal - pos
            lead.carry_backward = bool(float(np.linalg.norm(way)) > 1e-6 and float(
                geo.unit(way) @ back) > p.carry.back_cos)
        if lead.carry_backward:
            # the way goes back through the partners: hold (do not push them), report
            # blocked; the partner on that side, whose way it is, takes the lead
            lead.carry_stalled = True
            m.reason = 'the way to the goal goes back through the partners: holding'
            m.base_ref = pos.copy()
            return self.bm._track_base(t, percept, pos, 0.0, mode, base_target)
        # (a pair only: a middle carrier stands beside the object, outside the band)
        if not docking and back is not None and assignment is not None and \
                len(assignment.partners) == 1:
            out = self._straddle(t, percept, goal, back)
            if out is not None:
                return self.bm._track_base(t, percept, out,
                                           speed * self.bm._speed_ratio(percept), mode,
                                           base_target)
        if not lead.carry_stalled:
            m.reason = 'steering the object onto the goal' if docking else \
                'leading to the goal' + (' (planned around the team)'
                                         if lead.around_team else '')
        speed *= self.bm._speed_ratio(percept)
        return self.bm._track_base(t, percept, goal, speed, mode, base_target)

    def _lead_out_point(self, pos: np.ndarray, back: np.ndarray) -> np.ndarray:
        """
        Return where a new leader leads the team out to: ``lead_out.distance_m`` from its partners.

        Straight away from them (``-back``) while that way stays in free space (inside the
        area margin ``map.inflate_m``, off the remembered echoes, sampled every
        ``map.resolution_m``; a start inside the margin is left first); else the smallest
        turn (15 degree steps, up to ``lead_out.turn_deg`` either side) whose way stays free
        for ``lead_out.distance_m``; else the longest free way of those, to where it stops being
        free (ties to the smaller turn). The old leader comes out of what blocked it only as far
        as the team is led: when the point straight out lies outside the area margin (or
        beyond the world's edge), a lead-out that goes straight stalls against the wall after
        about 2 m, and the old leader, still in the pen's mouth, is swung into the pen's wall
        as the new one leads round it (or, in a corner, pushed into the walls). Falls back to
        the point straight out when no way is free at all.
        """
        p = self.params
        away = -np.asarray(back, dtype=float)
        straight = pos + p.lead_out.distance_m * away
        step = p.map.resolution_m
        count = max(1, int(math.ceil(p.lead_out.distance_m / step)))
        lengths = np.minimum(np.arange(1, count + 1) * step, p.lead_out.distance_m)
        turns = geo.turns(away)[:1 + 2 * int(p.lead_out.turn_deg // 15.0 + 1e-9)]
        free = self.bm._places_free(pos + lengths[None, :, None] * turns[:, None, :],
                                    self.bm._blocked())
        best, best_length = None, 0.0
        for k, row in enumerate(free):
            start = int(np.argmax(row)) if row.any() else len(row)
            stop = start + (int(np.argmin(row[start:])) if not row[start:].all()
                            else len(row) - start)
            length = float(lengths[stop - 1]) if stop > start else 0.0
            if length >= p.lead_out.distance_m - 1e-9:
                return pos + p.lead_out.distance_m * turns[k]
            if length > best_length + 1e-9:
                best, best_length = k, length
        return straight if best is None else pos + best_length * turns[best]

    def _swing(self, t: float, percept: PerceptionSnapshot, way: np.ndarray,
               back: np.ndarray) -> Optional[np.ndarray]:
        """
        Return where a leader whose way goes back at an angle heads to swing the team, or None.

        ``lead.swinging`` says whether it swung on the previous tick (the caller sets it).

        The carriers are pins on the object and a complying partner moves only with the force
        along it (the team is a towed trailer): a leader moving across the object's axis turns
        the object about the far end and pushes nobody. So a leader whose way points back
        along the object at an angle (cosine to the partners' side between ``carry.back_cos``
        and ``carry.swing_cos``) moves across the axis on its way's side until its way no longer
        points back (``carry.back_cos`` less the hysteresis), then leads along it. Only where
        the first ``carry.swing_check_m`` of the arc about the far end is free in its echo memory
        and inside the area, and while the way turns: a swing whose cosine has come down by
        less than ``SWING_MIN_PROGRESS`` over ``motion.progress_window_s`` stops, and the leader
        holds for another window (the lead changes hands). Straight back (cosine above
        ``carry.swing_cos``) it holds: that is the way through the partner, which a carrier that
        does not see what blocks its partner plans (leader_blocked: the carrier at the pen's
        mouth plans round the pen 39 degrees back along the object, the other straight
        through the pen; each held in turn).
        """
        m, p = self.m, self.params
        lead = self.lead
        c = float(geo.unit(way) @ back)
        if c >= p.carry.swing_cos or p.carry.swing_cos <= p.carry.back_cos or \
                t - m.swing_refused_s < p.motion.progress_window_s:
            return None
        across = way - (way @ back) * back
        if float(np.linalg.norm(across)) <= 1e-9:
            return None
        across = geo.unit(across)    # the way's side of the axis
        if not lead.swinging:
            lead.swing_progress.reset(t)
        lead.swing_progress.update(t, c, SWING_MIN_PROGRESS)
        if lead.swinging and lead.swing_progress.stalled(t, p.motion.progress_window_s):
            m.swing_refused_s = t
            return None
        pos = np.array(percept.pose[:2], dtype=float)
        far, reach = self._far_carrier(percept, back)
        if reach < 1e-6:
            return None
        blocked = self.bm._blocked()
        # the arc about the far end, from here, on that side
        r = pos - far
        turn = 1.0 if r[0] * across[1] - r[1] * across[0] >= 0.0 else -1.0
        arc = [pos]
        for a in np.arange(0.1, p.carry.swing_check_m + 1e-9, 0.1) / reach:
            ca, sa = math.cos(turn * a), math.sin(turn * a)
            arc.append(far + np.array([ca * r[0] - sa * r[1], sa * r[0] + ca * r[1]]))
        if all(self.bm._place_free(q, blocked) for q in arc[1:]) and (
                m.echo_map is None or all(m.echo_map.line_free(t, a, b, blocked)
                                          for a, b in zip(arc[:-1], arc[1:]))):
            return pos + across * (p.motion.slow_down_m + p.motion.lead_max_m)
        return None

    def _around_team(self, way: np.ndarray, back: Optional[np.ndarray]) -> bool:
        """
        Return whether a leader about to hold starts planning around its own team (and does).

        The echo memory has no cells for the team itself (its partners' echoes are masked),
        so a planned way may run back along the object, beside it, through where the partner
        stands (in leader_blocked, after the lead-out the carrier at the pen's mouth plans
        straight back along the object, 0.3 m off it, round the pen's nearer wall end; its
        swing toward that side finds the wall end on its arc, so it holds, the other
        carrier's way goes straight back through it, and the two hold in turn to the time
        limit). Once the lead has changed hands in the
        transport, a leader whose way goes back at an angle (cosine below ``carry.swing_cos``) and
        that did not swing plans again with the cells within ``carry.team_keep_off_m`` of the
        object (its end effector to the far carrier) taken as echo cells (inflated by
        ``map.inflate_m`` like any), and keeps doing so for the rest of its lead (the keeper's
        old path is dropped). Before the first change of leader, and straight back, it holds
        as before: that is the way out through the partner, which a blocked leader hands over
        (the role switch; the leader closed in by the pen planned out of its mouth at an
        angle, and planning around the team sent it into the pen's walls). Nor in the lead
        that began with this robot's lead-out: out
        of the corner the lead-out ended in, the new leader went round the team and pushed
        the old leader, still at the pen's mouth, back into the pen's side wall
        (a stalled lead-out in leader_blocked); holding, it hands the lead back. For a
        pair of carriers only (the caller). True when it starts.
        """
        m, p = self.m, self.params
        lead = self.lead
        if lead.led_out:
            return False
        if p.carry.team_keep_off_m <= 0.0 or not p.carry.plan or back is None or \
                not m.took_over or m.keeper is None or not p.map.plan_paths or \
                float(np.linalg.norm(way)) < 1e-6 or \
                float(geo.unit(way) @ back) >= p.carry.swing_cos:
            return False
        lead.around_team = True
        m.keeper.clear()
        return True

    def _team_band(self, percept: PerceptionSnapshot, back: np.ndarray) -> np.ndarray:
        """Return the cells within ``carry.team_keep_off_m`` of the object (to the far carrier)."""
        far, _ = self._far_carrier(percept, back)
        ee = np.array(percept.ee, dtype=float)
        return self.m.echo_map.zone_mask([(ee, far, self.params.carry.team_keep_off_m)])

    def _straddle(self, t: float, percept: PerceptionSnapshot, goal: np.ndarray,
                  back: np.ndarray) -> Optional[np.ndarray]:
        """
        Return where a leader heads instead of ``goal`` so the object straddles nothing, or None.

        The object and the carrier at its far end trail the leader like a towed trailer. A
        leader that turns round an obstacle's end before the trailer is clear of it drags the
        object across the obstacle and its partner into it (leader_blocked: the carrier
        outside the pen's mouth led round the pen's side while its partner was still inside,
        the object ended across the side wall and the team pressed against the pen for the
        rest of the run). So where the band (``carry.straddle_half_width_m`` each side: the
        partner's platform) from the leader's place ``carry.straddle_check_m`` along its way to the
        far carrier crosses a remembered echo (the echo cells, not inflated) while the band
        from where it stands does not, the leader first pulls the team straight away from its
        partners, along the object, where that place is free and the object stays clear; with
        no room for that it leads along its way as before. (Holding there instead, the
        carriers would hold in turn and deadlock in leader_blocked, the robot inside the pen
        finding no room to pull, the other its way back through it.) Once it has pulled,
        it leads along its way only when the band is clear ``STRADDLE_HYSTERESIS`` times as
        far ahead.
        The band is checked against this robot's echo memory and, with shared echoes kept
        apart (``carry.share_echoes_s`` above 0), the echoes the partner
        saw in the last ``carry.partner_echo_memory_s``: the wall the trailing carrier stands
        beside may be out of the leader's sonar range (leader_blocked: after the lead-out the new
        leader turned round the end of the pen's side wall, almost 3 m away, while the old
        leader was still behind it, and the object was dragged across it).
        None: the way keeps the object clear, the check is off, or the object already
        straddles an echo (then nothing here mends it). For a pair of carriers only (the
        caller): a middle carrier stands beside the object, outside the band, and a team of
        three pulled back could put it against a pillar.
        """
        m, p = self.m, self.params
        lead = self.lead
        was, lead.straddling = lead.straddling, False
        if p.carry.straddle_check_m <= 0.0 or m.echo_map is None:
            return None
        pos = np.array(percept.pose[:2], dtype=float)
        step = goal - pos
        length = float(np.linalg.norm(step))
        if length < 1e-6:
            return None
        far, _ = self._far_carrier(percept, back)
        occ = m.echo_map.occupied(t)
        if m.partner_map is not None and p.carry.share_echoes_s > 0.0:
            occ = occ | self.bm._partner_map().occupied(t)    # what the far carrier sees too
        if not self._band_free(t, pos, far, occ):
            return None
        # with hysteresis: once it has pulled out, the way must be clear half as far again
        # before it leads along it (else it pulled and led by turns, tick by tick)
        reach = p.carry.straddle_check_m * (STRADDLE_HYSTERESIS if was else 1.0)
        ahead = pos + step / length * min(length, reach)
        if self._band_free(t, ahead, far, occ):
            return None
        lead.straddling = True
        out = pos - back * p.carry.straddle_check_m
        blocked = m.echo_map.blocked(t)
        if self.bm._place_free(out, blocked) and m.echo_map.line_free(t, pos, out, blocked) and \
                self._band_free(t, out, far, occ):
            m.reason = 'the way would put an obstacle between the partners: pulling the ' \
                'team straight out first'
            return out
        return None

    def _band_free(self, t: float, a: np.ndarray, b: np.ndarray, occ: np.ndarray) -> bool:
        """Return whether the band (``carry.straddle_half_width_m``) about a-b is echo-free."""
        d = b - a
        if not d.any():
            return self.m.echo_map.line_free(t, a, b, occ)
        n = geo.unit(np.array([-d[1], d[0]])) * self.params.carry.straddle_half_width_m
        return all(self.m.echo_map.line_free(t, a + k * n, b + k * n, occ)
                   for k in (0.0, -1.0, 1.0))

    def _partners_side(self, percept: PerceptionSnapshot) -> Optional[np.ndarray]:
        """
        Return the unit direction along the object toward the partners, or None.

        An end carrier stands beyond its end on the object's axis, so the object (and the
        partners) continue from its platform through its end effector: the direction comes
        from the robot's own odometry and joints. (The object's detected pose would go stale
        behind a leader facing the way: the detector looks ahead.) None for a carrier between
        the ends.
        """
        if self.m.grasp_interior or percept.ee is None:
            return None
        side = geo.unit(np.array(percept.ee, dtype=float)
                        - np.array(percept.pose[:2], dtype=float))
        return side if side.any() else None

    def _far_carrier(self, percept: PerceptionSnapshot, back: np.ndarray
                     ) -> Tuple[np.ndarray, float]:
        """
        Return where the carrier at the far end of the object stands, and its distance.

        From this robot's own odometry and joints: its end effector, the object's length
        along ``back``, and a partner standing off its end as far as this robot does (the
        detector looks ahead, so behind a leader the object's detected pose goes stale).
        """
        pos = np.array(percept.pose[:2], dtype=float)
        ee = np.array(percept.ee, dtype=float)
        far = ee + (self.m.object_length_m + float(np.linalg.norm(ee - pos))) * back
        return far, float(np.linalg.norm(far - pos))


def transport(bm, t: float, tick: Tick) -> None:
    """
    Go from carry or comply to the other (role switched), release or approach (object lost).

    The lead-out only at the transport's first change of leader: later ones would undo each
    other when the carriers' plans disagree about the way.
    """
    m = bm.m
    team, assignment = tick.team, tick.assignment
    if team and assignment.phase == 'transport':
        want = 'carry' if assignment.role == 'leader' else 'comply'
        if want != m.state:
            bm._go(t, want, f'role switched to {assignment.role}')
            if want == 'carry':
                lead = bm.states['carry'].lead
                lead.lead_out_pending = bm.params.lead_out.distance_m > 0.0 and not m.took_over
            m.took_over = True
    release = (team and assignment.phase == 'release') or (
        not team and bm._delivered(tick.percept))
    if team and assignment.phase == 'release':
        release = True
    if release:
        bm._go(t, 'release', 'deliver: release')
    elif not m.grasped:
        bm._go(t, 'approach', 'object lost from the gripper')
