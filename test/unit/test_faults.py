"""SensorMonitor / FaultIntervals: each fault kind injected, safe state entered and left, one event each."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compactor_ros.config import load_config
from compactor_ros.errors import ConfigError
from compactor_ros.sensing.faults import (
    FaultIntervals,
    FaultKind,
    MonitorLimits,
    SensorMonitor,
    mask_intervals,
    valid_segments,
)

DT = 0.002  # 500 Hz
LIM = MonitorLimits(stale_after_s=0.05, saturation=150.0, stuck_n=20, recover_after_n=10)


def clean_stream(n: int, t0: float = 0.0, seed: int = 1):
    rng = np.random.default_rng(seed)
    t = t0 + DT * np.arange(n)
    a = 9.81 + rng.normal(0.0, 0.5, n)  # never repeats exactly
    return t, a


def run(mon: SensorMonitor, t, a, rx=None, tick_every: int = 1):
    usable, events = [], []
    for i, (ti, ai) in enumerate(zip(t, a, strict=True)):
        r = ti if rx is None else rx[i]
        if i % tick_every == 0:
            ev = mon.tick(r)
            if ev is not None:
                events.append(ev)
        ok, ev = mon.feed(ti, ai, r)
        usable.append(ok)
        if ev is not None:
            events.append(ev)
    return np.array(usable), events


def test_clean_stream_has_no_fault():
    mon = SensorMonitor("/seat/imu", LIM)
    t, a = clean_stream(2000)
    usable, events = run(mon, t, a)
    assert usable.all() and events == [] and mon.episodes == []
    assert not mon.safe() and mon.state.value == "OK"
    assert mon.intervals.intervals() == []


@pytest.mark.parametrize(
    "kind, inject",
    [
        (FaultKind.NONFINITE, lambda t, a, i: (t, np.where(np.arange(len(a)) == i, np.nan, a))),
        (FaultKind.NONFINITE, lambda t, a, i: (t, np.where(np.arange(len(a)) == i, np.inf, a))),
        (FaultKind.SATURATED, lambda t, a, i: (t, np.where(np.arange(len(a)) == i, -150.0, a))),
        (FaultKind.REPEATED, lambda t, a, i: (np.where(np.arange(len(t)) == i, t[i - 1], t), a)),
        (FaultKind.OUT_OF_ORDER, lambda t, a, i: (np.where(np.arange(len(t)) == i, t[i] - 0.5, t), a)),
    ],
)
def test_single_bad_sample_opens_one_episode_and_recovers(kind, inject):
    mon = SensorMonitor("/seat/imu", LIM)
    t, a = clean_stream(1000)
    i_bad = 400
    t, a = inject(t.copy(), a.copy(), i_bad)
    rx = DT * np.arange(len(t))  # receive times stay monotonic whatever the stamps do
    usable, events = run(mon, t, a, rx=rx)
    # exactly one episode: one "fault" event, then one "recovered" event
    assert [e.what for e in events] == ["fault", "recovered"]
    assert events[0].episode.kind is kind and kind.value in events[0].message
    assert len(mon.episodes) == 1
    ep = mon.episodes[0]
    # usable: everything before the fault; nothing from the fault until the recover_after_n-th good sample
    n_rec = LIM.recover_after_n
    i_end = i_bad + n_rec
    assert usable[:i_bad].all()
    assert not usable[i_bad:i_end].any()
    assert usable[i_end:].all()
    assert ep.end_s == pytest.approx(t[i_end]) and ep.count == 1 and not mon.safe()
    if kind in (FaultKind.REPEATED, FaultKind.OUT_OF_ORDER):
        assert t[i_bad - 1] < ep.start_s < t[i_bad + 1]  # just after the last good stamp
    else:
        assert ep.start_s == t[i_bad]
    # the excluded interval [start, end) covers exactly the unusable samples (in stamp time)
    good_stamps = np.ones(len(t), bool)
    if kind in (FaultKind.REPEATED, FaultKind.OUT_OF_ORDER):
        good_stamps[i_bad] = False  # its stamp is an earlier good sample's (or lies among them)
    np.testing.assert_array_equal(mon.intervals.mask(t)[good_stamps], ~usable[good_stamps])


def test_safe_state_during_episode():
    mon = SensorMonitor("/cab_floor/imu", LIM)
    t, a = clean_stream(300)
    a[100:150] = np.nan
    safe = []
    for ti, ai in zip(t, a, strict=True):
        mon.feed(ti, ai)
        safe.append(mon.safe())
    safe = np.array(safe)
    assert not safe[:100].any()
    assert safe[100 : 150 + LIM.recover_after_n - 1].all()
    assert not safe[150 + LIM.recover_after_n - 1 :].any()
    assert len(mon.episodes) == 1 and mon.episodes[0].count == 50


def test_stuck_sensor():
    mon = SensorMonitor("/seat/imu", LIM)
    t, a = clean_stream(600)
    a[200:260] = 9.81  # 60 identical samples
    usable, events = run(mon, t, a)
    n = LIM.stuck_n
    assert [e.what for e in events] == ["fault", "recovered"]
    assert events[0].episode.kind is FaultKind.STUCK
    assert usable[: 200 + n - 1].all()  # the first n-1 repeats are indistinguishable from good data
    assert not usable[200 + n - 1 : 259 + LIM.recover_after_n].any()
    assert usable[259 + LIM.recover_after_n :].all()
    assert mon.episodes[0].count == 60 - (n - 1)


def test_stuck_disabled_and_saturation_disabled():
    lim = MonitorLimits(stale_after_s=1.0, saturation=math.inf, stuck_n=0, recover_after_n=1)
    mon = SensorMonitor("x", lim)
    for k in range(100):
        ok, ev = mon.feed(k * DT, 1.0e6)
        assert ok and ev is None


def test_stale_stream_detected_by_tick_and_recovers():
    mon = SensorMonitor("/seat/imu", LIM)
    t, a = clean_stream(1000)
    keep = np.ones(len(t), bool)
    keep[300:400] = False  # 0.2 s without messages (> 0.05 s)
    # the timer ticks every 10 ms of receive time, messages arrive at their stamps
    events, usable = [], {}
    ticks = np.arange(0.0, t[-1], 0.01)
    ti = 0
    for k in range(len(t)):
        while ti < len(ticks) and ticks[ti] <= t[k]:
            ev = mon.tick(ticks[ti])
            if ev is not None:
                events.append((ticks[ti], ev))
            ti += 1
        if keep[k]:
            ok, ev = mon.feed(t[k], a[k])
            usable[k] = ok
            if ev is not None:
                events.append((t[k], ev))
    assert [e.what for _, e in events] == ["fault", "recovered"]
    t_det, ev = events[0]
    assert ev.episode.kind is FaultKind.STALE
    # detected within one tick after stale_after_s has elapsed since the last message
    assert t[299] + LIM.stale_after_s < t_det <= t[299] + LIM.stale_after_s + 0.01 + 1e-12
    # data resumes at 400: recover_after_n samples held back, then usable again
    assert not any(usable[k] for k in range(400, 399 + LIM.recover_after_n))
    assert all(usable[k] for k in range(399 + LIM.recover_after_n, 1000))
    ((s, e),) = mon.intervals.intervals()
    assert t[299] < s < t[300] and e == pytest.approx(t[399 + LIM.recover_after_n])
    # the last good sample before the gap is not excluded
    assert not mon.intervals.mask([t[299]])[0]


def test_never_started_stream_is_stale():
    mon = SensorMonitor("/seat/suspension", LIM)
    assert mon.tick(10.0) is None  # first tick sets the reference
    assert mon.tick(10.04) is None
    ev = mon.tick(10.06)
    assert ev is not None and ev.episode.kind is FaultKind.STALE and mon.safe()
    assert mon.tick(10.2) is None  # no second event in the same episode
    assert len(mon.episodes) == 1


def test_two_episodes_two_event_pairs_and_intervals():
    mon = SensorMonitor("/seat/imu", LIM)
    t, a = clean_stream(2000)
    a[300:305] = np.nan
    a[1000] = 1e3
    a[1003] = np.inf  # during the second episode's recovery: same episode, counted
    usable, events = run(mon, t, a)
    assert [e.what for e in events] == ["fault", "recovered", "fault", "recovered"]
    assert len(mon.episodes) == 2
    ep2 = mon.episodes[1]
    assert ep2.kind is FaultKind.SATURATED and ep2.kinds == {FaultKind.SATURATED, FaultKind.NONFINITE}
    assert ep2.count == 2 and ep2.end_s == pytest.approx(t[1003 + LIM.recover_after_n])
    np.testing.assert_array_equal(mon.intervals.mask(t), ~usable)
    s = mon.summary()
    assert s["episodes"] == 2 and s["bad_samples"] == 7 and s["state"] == "OK"
    assert s["episodes_by_kind"] == {"nonfinite": 1, "saturated": 1}


def test_rewind_is_one_episode_not_permanent():
    mon = SensorMonitor("/seat/imu", LIM)
    t, a = clean_stream(500)
    t2 = np.concatenate([t, t])  # a looped bag starts over
    a2 = np.concatenate([a, a + 0.01])
    usable, events = run(mon, t2, a2, tick_every=10**9)
    assert [e.what for e in events] == ["fault", "recovered"]
    assert events[0].episode.kind is FaultKind.OUT_OF_ORDER
    assert usable[500 + LIM.recover_after_n :].all()


def test_open_interval_extends_and_reset_closes():
    mon = SensorMonitor("s", LIM)
    mon.feed(0.0, 1.0)
    mon.feed(0.001, np.nan)
    assert mon.intervals.is_open
    assert mon.intervals.mask([0.0, 0.001, 1e9]).tolist() == [False, True, True]
    mon.reset()
    assert not mon.safe() and not mon.intervals.is_open and mon.episodes[0].end_s is not None


def test_vector_values():
    mon = SensorMonitor("pair", LIM)
    assert mon.feed(0.0, (0.1, 0.2))[0]
    ok, ev = mon.feed(0.002, (0.1, math.nan))
    assert not ok and ev.episode.kind is FaultKind.NONFINITE


def test_mask_intervals_against_brute_force():
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0, 10, 5000))
    iv = [(1.0, 2.0), (1.5, 3.0), (5.0, 5.0), (7.25, math.inf), (-math.inf, 0.1)]
    brute = np.zeros(t.size, bool)
    for a, b in iv:
        brute |= (t >= a) & (t < b)
    np.testing.assert_array_equal(mask_intervals(t, iv), brute)
    np.testing.assert_array_equal(mask_intervals(t, []), np.zeros(t.size, bool))
    fi = FaultIntervals()
    fi.add(1.0, 2.0)
    fi.add(1.5, 3.0)
    assert fi.intervals() == [(1.0, 3.0)]
    assert fi.excluded_s(0.0, 2.5) == pytest.approx(1.5)


def test_valid_segments():
    m = np.array([1, 0, 0, 1, 1, 0, 0, 0, 1, 0], bool)
    segs = valid_segments(m)
    assert [(s.start, s.stop) for s in segs] == [(1, 3), (5, 8), (9, 10)]
    assert [(s.start, s.stop) for s in valid_segments(m, min_len=3)] == [(5, 8)]
    assert [(s.start, s.stop) for s in valid_segments(np.zeros(4, bool))] == [(0, 4)]


@pytest.mark.parametrize(
    "kwargs, key",
    [
        ({"stale_after_s": 0.0}, "stale_after_s"),
        ({"stale_after_s": math.nan}, "stale_after_s"),
        ({"saturation": -1.0}, "saturation"),
        ({"stuck_n": 1}, "stuck_n"),
        ({"recover_after_n": 0}, "recover_after_n"),
    ],
)
def test_bad_limits_raise_config_error(kwargs, key):
    base = {"stale_after_s": 0.1, "saturation": 100.0, "stuck_n": 10, "recover_after_n": 5}
    base.update(kwargs)
    with pytest.raises(ConfigError, match=key):
        MonitorLimits(**base)


def test_from_config_missing_key_and_present(tmp_path):
    cfg = load_config()
    if cfg.get("sensing.monitor.stale_after_s") is None:
        with pytest.raises(ConfigError, match=r"sensing\.monitor\.stale_after_s"):
            MonitorLimits.from_config(cfg)
    schema = tmp_path / "schema.yaml"
    schema.write_text(
        "sensing:\n  monitor:\n"
        "    stale_after_s: {value: 0.1, unit: s, tag: design}\n"
        "    saturation: {value: 0.0, unit: m/s^2, tag: design}\n"
        "    stuck_n: {value: 50, tag: design}\n"
        "    recover_after_n: {value: 20, tag: design}\n"
    )
    lim = MonitorLimits.from_config(load_config(schema_path=schema))
    assert lim == MonitorLimits(0.1, math.inf, 50, 20)


def test_shipped_config_block_builds_every_sensing_object():
    """Once config/compactor.yaml carries the sensing block, every from_config works on it."""
    from compactor_ros.sensing import DeflectionEstimator, SensorModel

    cfg = load_config()
    if cfg.get("sensing.monitor.stale_after_s") is None:
        pytest.skip("config/compactor.yaml has no sensing block yet (change request in the issue-7 report)")
    lim = MonitorLimits.from_config(cfg)
    assert lim.recover_after_n >= 1
    assert DeflectionEstimator.from_config(cfg).corner_hz == cfg.sensing.estimator.corner_hz
    assert SensorModel.from_config(cfg).rate_hz == cfg.sensing.sensor.rate_hz


def test_metrics_inputs_lock_step_pairs_by_stamp_and_flags_the_episode():
    from compactor_ros.sensing.inputs import MetricsInputs

    g = 9.81
    mi = MetricsInputs(LIM, gravity=g)
    out = []
    for k in range(600):
        t = k * 1e-3
        zs = g + math.sin(k * 0.01) if not 200 <= k < 205 else math.nan
        zf = g + 0.5 * math.cos(k * 0.02)
        if k == 300:  # the floor sample of this stamp is lost: the seat one is never paired
            out += mi.seat(t, zs)
            continue
        out += mi.floor(t, zf) if k % 2 else mi.seat(t, zs)
        out += mi.seat(t, zs) if k % 2 else mi.floor(t, zf)
    ts = np.array([o[0] for o in out])
    valid = np.array([o[3] for o in out])
    assert ts.size == 599 and np.all(np.diff(ts) > 0)
    # gravity removed, right stream in the right slot
    k = 100
    assert out[k][1] == pytest.approx(math.sin(k * 0.01))
    assert out[k][2] == pytest.approx(0.5 * math.cos(k * 0.02))
    bad = ~valid
    assert bad[200:205 + LIM.recover_after_n - 1].all() and bad.sum() == 5 + LIM.recover_after_n - 1
    events = mi.pop_events()
    assert [e.what for e in events] == ["fault", "recovered"] and mi.pop_events() == []
    # the metrics node's log line says what the metrics do with it, not what a controller would
    msg = events[0].message
    assert msg.endswith("interval excluded from the metrics") and "controller" not in msg
    s = mi.summary()
    assert s["excluded_samples"] == bad.sum() and s["valid_samples"] == valid.sum()
    assert s["unpaired_samples"] == 1 and len(s["excluded_intervals"]) == 1


def test_metrics_inputs_wall_clock_resamples_and_excludes_a_stale_gap():
    from compactor_ros.sensing.inputs import MetricsInputs

    g = 9.81
    rng = np.random.default_rng(21)
    mi = MetricsInputs(LIM, gravity=g, rate_hz=500.0)
    n = 3000
    ts = np.arange(n) / 500.0 + rng.normal(0, 40e-6, n)
    tf = np.arange(n) / 500.0 + 3e-4 + rng.normal(0, 40e-6, n)
    silent = (tf > 2.0) & (tf < 2.3)  # the floor IMU stops for 0.3 s
    events = sorted([(t, 0) for t in ts] + [(t, 1) for t, s in zip(tf, silent, strict=True) if not s])
    out = []
    next_tick = 0.0
    for t, i in events:
        while next_tick <= t:
            mi.tick(next_tick)
            next_tick += 0.01
        z = g + (np.sin(3 * t) if i == 0 else 0.2 * np.cos(5 * t))
        out += mi.seat(t, z) if i == 0 else mi.floor(t, z)
    tk = np.array([o[0] for o in out])
    valid = np.array([o[3] for o in out])
    assert np.allclose(np.diff(tk), 1 / 500.0)
    assert tk.size > n - 200  # the grid covers the run (NaN, not holes, in the gap)
    ok = valid & (np.abs(tk - 2.15) > 1.0)
    seat = np.array([o[1] for o in out])
    np.testing.assert_allclose(seat[ok], np.sin(3 * tk[ok]), atol=2e-4)
    # excluded: from the last floor sample before the gap until the recovery after it
    ((a, b),) = mi.intervals()
    assert 1.99 < a < 2.01 and 2.3 < b < 2.3 + (LIM.recover_after_n + 2) / 500.0
    assert not valid[(tk > a + 0.003) & (tk < b - 0.003)].any()
    assert valid[(tk < a - 0.01) | (tk > b + 0.01)].all()
    assert [e.what for e in mi.pop_events()] == ["fault", "recovered"]
