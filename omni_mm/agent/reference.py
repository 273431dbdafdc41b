# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""
The reference impedance_control tracks, and the parameters of that node.

:func:`reference_from_payload` turns a decoded ``reference`` payload into plain numbers;
:func:`select_mode` decides, from the reference's age, its mode and the e-stop, what the
controller does this tick (hold still or track); :func:`with_wrist_heading` adds the 3-link
arm's wrist heading to the task reference. Pure Python.
"""

from dataclasses import dataclass, field
import math
from typing import Optional, Tuple

from omni_mm import msgs
from omni_mm.control.params import ControlParams
from omni_mm.params import param, validate


@dataclass(frozen=True)
class ImpedanceControlParams:
    """Parameters of the impedance_control node (``config/impedance_control.yaml``)."""

    period_s: float = param(0.02, 'control period when trigger is timer', unit='s',
                            low=0.001, high=1.0)
    trigger: str = param('joint_states', 'answer every joint_states (lockstep) or tick on a '
                         'timer', choices=('joint_states', 'timer'))
    reference_timeout_s: float = param(1.0, 'an older reference stops the robot', unit='s',
                                       low=0.0, low_open=True, dynamic=True)
    watchdog_timeout_s: float = param(
        0.25, "dead man's switch: no e_stop from the watchdog (renewed at every check) for this "
        'long, once heard, holds the robot still until it comes again (0 = off)', unit='s',
        low=0.0, high=60.0)
    force_timeout_s: float = param(0.5, 'an older F_obs counts as zero', unit='s', low=0.0,
                                   low_open=True, dynamic=True)
    wrench_timeout_s: float = param(0.5, 'an older wrist wrench counts as zero', unit='s',
                                    low=0.0, low_open=True, dynamic=True)
    impedance_period_s: float = param(0.1, 'period of the impedance publication', unit='s',
                                      low=0.0)
    max_dt_s: float = param(0.1, 'largest control step handed to the controller', unit='s',
                            low=0.001)
    wrist_max_error_rad: float = param(
        0.05, '3-link arm: the wrist heading reference is at most this far from the heading '
        'now (a load turns the light wrist faster than its joint speed limit: it yields, and '
        'comes back to its heading to the platform at most position_gain x this)', unit='rad',
        low=0.0, low_open=True, high=math.pi, dynamic=True)
    #: the control laws (``control.ik.*``, ``control.impedance.*``, ...); M_d, B_d, K_d and
    #: ``control.fuzzy_enabled`` can change at run time
    control: ControlParams = field(default_factory=ControlParams)

    def __post_init__(self) -> None:
        """Validate every field."""
        validate(self)


@dataclass(frozen=True)
class TrackedReference:
    """A decoded reference (world frame, SI)."""

    stamp_s: float
    mode: str
    x_d: Tuple[float, float]
    xd_d: Tuple[float, float]
    xdd_d: Tuple[float, float]
    theta_d: Optional[float]
    base_offset: Optional[Tuple[float, float]]
    obstacle_gain: float = 1.0


def reference_from_payload(data: msgs.behaviour.Reference) -> TrackedReference:
    """Build a :class:`TrackedReference` from a decoded ``reference`` payload."""
    return TrackedReference(
        stamp_s=data.stamp_s, mode=data.mode, x_d=data.x_d, xd_d=data.xd_d,
        xdd_d=data.xdd_d, theta_d=data.theta_d, base_offset=data.base_offset,
        obstacle_gain=data.obstacle_gain)


def select_mode(now_s: float, reference: Optional[TrackedReference], e_stop: bool,
                params: ImpedanceControlParams,
                watchdog_silent_s: Optional[float] = None) -> Tuple[str, str]:
    """
    Return (mode, why): ``'stop'`` or the reference's mode.

    Stop when the watchdog is lost (``watchdog_silent_s``: its silence, from
    :meth:`omni_mm.agent.watchdog.DeadMansSwitch.silent_s`), the e-stop is set, no reference
    arrived yet, it is older than ``reference_timeout_s`` or its mode is ``idle``.
    """
    if watchdog_silent_s is not None:
        return 'stop', f'watchdog lost: no e_stop for {watchdog_silent_s:.3f} s'
    if e_stop:
        return 'stop', 'e-stop'
    if reference is None:
        return 'stop', 'no reference'
    if now_s - reference.stamp_s > params.reference_timeout_s:
        return 'stop', f'reference is {now_s - reference.stamp_s:.2f} s old'
    if reference.mode == 'idle':
        return 'stop', 'idle'
    return reference.mode, 'tracking'


def with_wrist_heading(x_d, xd_d, xdd_d, theta_d, wrist_rel_rad: float, yaw_hold_rad: float,
                       phi_now_rad: Optional[float] = None,
                       max_error_rad: float = math.inf):
    """
    Return the 3-link arm's task reference: the 2-D end-effector one plus the wrist heading.

    The behaviour layer gives the end effector's position only (a grasp holds a point); the
    3-link arm's task also has the heading phi of its last link. It is kept at the angle
    ``wrist_rel_rad`` to the platform: ``phi_d = theta_d + wrist_rel_rad``, with the rates of
    ``theta_d`` (a number, or (yaw, rate, acceleration); None: the yaw held, ``yaw_hold_rad``).
    The heading is taken within half a turn of ``phi_now_rad`` (the heading now), so that a yaw
    wrapped at +-pi does not turn the wrist round, and at most ``max_error_rad`` from it: the
    velocity-servoed wrist of the 3-link arm (its last link 0.15 m, 0.7 kg) is turned by the
    grasp force of a pulled bar faster than its 2 rad/s limit, and a heading held against it
    saturated the joint while the wrist spun round (the end effector swinging 0.3 m about the
    wrist joint, mixed_arms); bounded, the wrist yields to the load (aligns with the pull) and
    comes back once it is off.

    :returns: ``(x_d, xd_d, xdd_d)``, three values each
    """
    if theta_d is None:
        yaw, rate, accel = float(yaw_hold_rad), 0.0, 0.0
    else:
        values = (list(theta_d) if isinstance(theta_d, (list, tuple)) else [theta_d]) + [0.0] * 2
        yaw, rate, accel = (float(v) for v in values[:3])
    phi = yaw + wrist_rel_rad
    if phi_now_rad is not None:
        phi += 2.0 * math.pi * round((phi_now_rad - phi) / (2.0 * math.pi))
        phi = phi_now_rad + min(max(phi - phi_now_rad, -max_error_rad), max_error_rad)
    return ((*x_d[:2], phi), (*xd_d[:2], rate), (*xdd_d[:2], accel))
