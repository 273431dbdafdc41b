# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Watchdog timing with an injected clock: stale streams, lost partners, no progress, reset."""

from omni_mm.agent.reference import ImpedanceControlParams, select_mode, TrackedReference
from omni_mm.agent.watchdog import DeadMansSwitch, Watchdog, WatchdogParams
from omni_mm.params import ConfigError, load_node_params
from omni_mm.resources import config_path
import pytest

DT = 0.01


def _run(wd, t0, t1, feed):
    """Step the clock from t0 to t1 by DT, feeding then checking; return the statuses."""
    out = []
    n = int(round((t1 - t0) / DT))
    for k in range(1, n + 1):
        t = round(t0 + k * DT, 9)
        feed(t)
        if abs((t / wd.params.check_period_s) - round(t / wd.params.check_period_s)) < 1e-6:
            out.append(wd.check(t))
    return out


def _feed_all(wd, skip=()):
    def feed(t):
        for s in wd.params.streams:
            if s not in skip:
                wd.heard(s, t)
    return feed


def test_parameters_validate_and_yaml_matches():
    assert load_node_params(WatchdogParams, config_path('watchdog.yaml'),
                            'watchdog') == WatchdogParams()
    assert WatchdogParams().worst_latency_s <= 0.25 + 1e-9
    with pytest.raises(ConfigError, match='stream_timeouts_s'):
        WatchdogParams(streams=('odom',), stream_timeouts_s=(0.1, 0.2))
    with pytest.raises(ConfigError, match='check_period_s'):
        WatchdogParams(check_period_s=0.0)


def test_healthy_streams_never_trip():
    wd = Watchdog(WatchdogParams())
    statuses = _run(wd, 0.0, 5.0, _feed_all(wd))
    assert not any(s.tripped or s.faults for s in statuses)


def test_never_heard_streams_are_not_faults():
    wd = Watchdog(WatchdogParams())
    assert not wd.check(10.0).tripped


@pytest.mark.parametrize('stream', WatchdogParams().streams)
def test_a_silent_stream_trips_within_the_latency_bound(stream):
    wd = Watchdog(WatchdogParams())
    _run(wd, 0.0, 1.0, _feed_all(wd))
    statuses = _run(wd, 1.0, 2.0, _feed_all(wd, skip=(stream,)))
    first = next(s for s in statuses if s.tripped)
    latency = first.stamp_s - 1.0
    assert 0.2 - 1e-9 < latency <= WatchdogParams().worst_latency_s + 1e-9
    assert [f.name for f in first.faults] == [f'stream/{stream}']
    assert first.trip_causes == first.faults


def test_trip_is_latched_until_reset_and_reset_needs_the_cause_gone():
    wd = Watchdog(WatchdogParams(auto_reset_s=0.0))
    _run(wd, 0.0, 1.0, _feed_all(wd))
    _run(wd, 1.0, 1.5, _feed_all(wd, skip=('perception',)))
    assert wd.tripped
    ok, message = wd.reset(1.5)
    assert not ok and 'stream/perception' in message
    statuses = _run(wd, 1.5, 2.5, _feed_all(wd))  # the sibling is back
    assert all(s.tripped and not s.faults for s in statuses)  # still latched
    ok, message = wd.reset(2.5)
    assert ok and message == 'reset' and not wd.check(2.5).tripped
    assert wd.trips == 1


def test_auto_reset_after_the_cause_is_gone():
    wd = Watchdog(WatchdogParams(auto_reset_s=0.5))
    _run(wd, 0.0, 1.0, _feed_all(wd))
    _run(wd, 1.0, 1.5, _feed_all(wd, skip=('odom',)))
    statuses = _run(wd, 1.5, 2.5, _feed_all(wd))
    cleared = next(s for s in statuses if not s.tripped)
    assert 1.5 + 0.5 - 1e-9 <= cleared.stamp_s <= 1.5 + 0.5 + 2 * 0.05 + 1e-9


def test_a_lost_partner_trips_only_while_carrying():
    params = WatchdogParams(streams=(), stream_timeouts_s=())
    wd = Watchdog(params)

    def beat(t):
        wd.partner_heartbeat('robot2', False, t)
    _run(wd, 0.0, 1.0, lambda t: None)
    assert not wd.check(1.0).tripped  # not carrying: nobody to watch
    wd.set_partners(['robot2'], 1.0)
    assert not any(s.tripped for s in _run(wd, 1.0, 2.0, beat))
    statuses = _run(wd, 2.0, 3.0, lambda t: None)
    first = next(s for s in statuses if s.tripped)
    assert params.partner_timeout_s < first.stamp_s - 2.0 <= params.worst_latency_s + 1e-9
    assert first.faults[0].name == 'partner/robot2'
    wd.set_partners([], 3.0)
    assert wd.reset(3.0)[0]


def test_a_new_partner_gets_a_full_time_out():
    wd = Watchdog(WatchdogParams(streams=(), stream_timeouts_s=()))
    wd.set_partners(['robot3'], 10.0)
    assert not wd.check(10.15).tripped
    assert wd.check(10.25).tripped


def test_a_partner_fault_trips_this_robot_too_unless_disabled():
    for trip, expected in ((True, True), (False, False)):
        wd = Watchdog(WatchdogParams(streams=(), stream_timeouts_s=(),
                                     trip_on_partner_fault=trip))
        wd.set_partners(['robot2'], 0.0)
        wd.partner_heartbeat('robot2', True, 0.05)
        assert wd.check(0.1).tripped is expected


def test_blocked_when_commanded_without_progress_and_not_otherwise():
    params = WatchdogParams(streams=(), stream_timeouts_s=())
    wd = Watchdog(params)
    x = [0.0]

    def moving(t):
        x[0] += 0.5 * DT
        wd.odom(x[0], 0.0, t)
        wd.commanded(True, t)

    def stuck(t):
        wd.odom(x[0], 0.0, t)
        wd.commanded(True, t)
    assert not any(s.blocked for s in _run(wd, 0.0, 5.0, moving))
    statuses = _run(wd, 5.0, 8.0, stuck)
    first = next(s for s in statuses if s.blocked)
    earliest = params.no_progress_s - params.min_progress_m / 0.5  # the last 5 cm count
    assert earliest - 0.06 <= first.stamp_s - 5.0 <= params.no_progress_s + 0.06
    assert not first.tripped  # blocked is reported, not tripped, by default
    wd.commanded(False, 8.0)
    assert not wd.check(8.0).blocked  # not commanded: standing still is fine


def test_blocked_trips_when_asked():
    wd = Watchdog(WatchdogParams(streams=(), stream_timeouts_s=(), trip_on_blocked=True))
    statuses = _run(wd, 0.0, 3.0, lambda t: (wd.odom(1.0, 1.0, t), wd.commanded(True, t)))
    assert statuses[-1].tripped and statuses[-1].trip_causes[0].name == 'progress'


def test_status_payload_matches_the_schema():
    from omni_mm import msgs
    wd = Watchdog(WatchdogParams())
    wd.heard('odom', 0.0)
    status = wd.check(1.0)
    msgs.encode('watchdog_state', status.to_dict('robot1'))


# --- the dead man's switch on the watchdog's e_stop renewals ---

def _renewed_until(switch, t_end, period=0.05, t0=10.0):
    """Renew every ``period`` from ``t0`` to ``t_end``; return the silences asked each DT."""
    out = []
    t = t0
    next_renewal = t0
    while t <= t_end + 1e-9:
        if t >= next_renewal - 1e-9:
            switch.heard(t)
            next_renewal += period
        out.append((round(t, 3), switch.silent_s(t)))
        t = round(t + DT, 9)
    return out


def test_dead_mans_switch_is_disarmed_until_the_first_renewal():
    switch = DeadMansSwitch(0.25)
    assert not switch.armed and switch.silent_s(100.0) is None   # no watchdog: not held
    switch.heard(100.0)
    assert switch.armed and switch.silent_s(100.2) is None
    assert switch.silent_s(100.3) == pytest.approx(0.3)
    assert DeadMansSwitch(0.0).silent_s(5.0) is None
    off = DeadMansSwitch(0.0)
    off.heard(1.0)
    assert not off.armed and off.silent_s(1e6) is None
    with pytest.raises(ConfigError):
        DeadMansSwitch(float('nan'))
    with pytest.raises(ConfigError):
        DeadMansSwitch(-0.1)


def test_dead_mans_switch_trips_within_its_budget_and_clears_on_renewals():
    switch = DeadMansSwitch(0.25)
    # renewed every 0.05 s: never lost
    assert all(silent is None for _, silent in _renewed_until(switch, 20.0))
    last = 20.0
    lost = [(t, silent) for t, silent in ((round(last + k * DT, 3), switch.silent_s(
        round(last + k * DT, 3))) for k in range(1, 60)) if silent is not None]
    # lost at the first time past the budget, counted from the last renewal
    first_t, first_silent = lost[0]
    assert first_t == pytest.approx(last + 0.26)
    assert first_silent == pytest.approx(0.26) and first_silent > switch.timeout_s
    assert switch.lapses == 1
    switch.heard(21.0)          # the watchdog is back (a respawn)
    assert switch.silent_s(21.0) is None and switch.silent_s(21.2) is None
    switch.silent_s(21.5)
    assert switch.lapses == 2


def test_dead_mans_switch_heard_before_the_clock_counts_from_the_first_question():
    switch = DeadMansSwitch(0.25)
    switch.heard(None)          # the latched e_stop of a node started mid-mission
    assert switch.armed
    assert switch.silent_s(60.0) is None       # from now, not from time 0
    assert switch.silent_s(60.2) is None
    assert switch.silent_s(60.3) == pytest.approx(0.3)


def test_a_lost_watchdog_stops_the_controller_before_anything_else():
    params = ImpedanceControlParams()
    ref = TrackedReference(10.0, 'carry', (0.0, 0.0), (0.0, 0.0), (0.0, 0.0), None, None)
    assert select_mode(10.1, ref, False, params) == ('carry', 'tracking')
    mode, why = select_mode(10.1, ref, False, params, watchdog_silent_s=0.3)
    assert mode == 'stop' and why == 'watchdog lost: no e_stop for 0.300 s'
    assert select_mode(10.1, ref, True, params, watchdog_silent_s=0.3)[0] == 'stop'
    assert params.watchdog_timeout_s == load_node_params(
        ImpedanceControlParams, config_path('impedance_control.yaml'),
        'impedance_control').watchdog_timeout_s


def test_the_dead_mans_budget_is_a_few_watchdog_checks():
    # the renewals come one per check: the switch's budget must leave room for a late one
    wd = load_node_params(WatchdogParams, config_path('watchdog.yaml'), 'watchdog')
    ic = load_node_params(ImpedanceControlParams, config_path('impedance_control.yaml'),
                          'impedance_control')
    from omni_mm.agent.negotiation_params import NegotiationParams
    ng = load_node_params(NegotiationParams, config_path('negotiation.yaml'), 'negotiation')
    assert ic.watchdog_timeout_s >= 3 * wd.check_period_s
    assert ng.watchdog_timeout_s == ic.watchdog_timeout_s
