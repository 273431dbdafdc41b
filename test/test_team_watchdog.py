# Copyright 2026 The omni_mm authors. Licensed under the Apache License, Version 2.0.
"""Watchdog timing with an injected clock: stale streams, lost partners, no progress, reset."""

from omni_mm.agent.watchdog import Watchdog, WatchdogParams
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
