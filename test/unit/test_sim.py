"""In-process closed loop (sim/loop.py): lock-step timing, warm-up handling, path identity, summary."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from compactor_ros.config import load_config
from compactor_ros.errors import ConfigError
from compactor_ros.model.plant import Plant
from compactor_ros.sim import SimResult, simulate
from compactor_ros.sim.result import rms

SHORT = {"run.duration_s": 2.0, "run.warmup_s": 1.0}


class Recorder:
    """A controller stand-in: records every call and returns a fixed command sequence."""

    def __init__(self, u=lambda k: 0.0):
        self.calls = []
        self.u = u
        self.resets = 0

    def reset(self):
        self.resets += 1
        self.calls.clear()

    def update(self, t, e, ec, seat_vel):
        self.calls.append((t, e, ec, seat_vel))
        return self.u(len(self.calls) - 1)

    def stats(self):
        return {"n_updates": len(self.calls)}


def _cfg(**ov):
    return load_config(overrides={**SHORT, **ov})


def test_passive_result_shape_and_times():
    cfg = _cfg(**{"run.model": "2d"})
    res = simulate(cfg)
    assert isinstance(res, SimResult)
    n = round(2.0 / 0.001)
    for arr in (res.t, res.seat_acc, res.floor_acc, res.e, res.ec, res.seat_vel, res.force, res.u):
        assert arr.shape == (n,)
    k = np.arange(1000, 1000 + n)  # warm-up (1 s) left out; t_k = k·dt_ns/1e9
    assert np.array_equal(res.t, (k * 1_000_000) / 1e9)
    assert res.fs == 1000.0
    assert res.duration_s == pytest.approx(2.0)
    assert res.wall_s > 0 and res.real_time_factor > 0
    s = res.summary()
    assert s["seat_a_rms"] == pytest.approx(np.sqrt(np.mean(res.seat_acc**2)))
    assert s["floor_a_rms"] == pytest.approx(rms(res.floor_acc))
    json.dumps(s, allow_nan=False)


def test_controller_path_with_zero_command_equals_numba_path():
    cfg = _cfg(**{"run.model": "3d", "run.seat": "nss"})
    a = simulate(cfg)  # whole run inside numba
    rec = Recorder()
    b = simulate(cfg, controller=rec)  # Python lock-step loop, u = 0
    for name in ("t", "seat_acc", "floor_acc", "e", "ec", "seat_vel", "force", "u"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert rec.resets == 1
    assert b.controller_stats == {"n_updates": 3000}


def test_lock_step_timing():
    # m_k → u_k = update(t_k, e_k, ec_k, v_k) → the plant integrates [t_k, t_k+1) with u_k held
    cfg = _cfg(**{"run.model": "1d", "run.seat": "sac"})
    u_of = lambda k: 40.0 * np.sin(0.01 * k)  # noqa: E731
    rec = Recorder(u_of)
    res = simulate(cfg, controller=rec)
    n_tot = 3000
    ts = np.array([c[0] for c in rec.calls])
    assert np.array_equal(ts, (np.arange(n_tot) * 1_000_000) / 1e9)
    # independent replay with the Plant and the same command sequence
    p = Plant(cfg)
    m = p.reset()
    for k in range(n_tot):
        assert (m.t, m.e, m.ec, m.seat_vel) == rec.calls[k]
        if k >= 1000:
            r = k - 1000
            assert res.seat_acc[r] == m.seat_acc and res.u[r] == u_of(k)
        if k < n_tot - 1:
            m = p.step(u_of(k))
            assert m.u == u_of(k)


def test_sac_runs_with_the_real_controller():
    cfg = _cfg(**{"run.model": "1d", "run.seat": "sac+nss"})
    res = simulate(cfg)
    assert np.any(res.u != 0.0)
    assert res.controller_stats
    s = res.summary()
    assert s["seat"] == "sac+nss"
    json.dumps(s, allow_nan=False)


def test_progress_is_monotonic_and_completes():
    seen = []
    simulate(_cfg(**{"run.model": "1d"}), progress=seen.append)
    assert seen[-1] == 1.0
    assert all(b >= a for a, b in itertools.pairwise(seen))
    assert len(seen) > 10


def test_coarse_exchange_and_too_short_record():
    cfg = load_config(overrides={"run.duration_s": 1.0, "run.dt_exchange": 0.01, "run.warmup_s": 0.0,
                                 "run.substeps": 10})
    res = simulate(cfg)
    assert len(res.t) == 100 and res.fs == 100.0
    with pytest.raises(ConfigError, match="duration"):
        simulate(cfg, plant=_NoRecord())


class _NoRecord:
    n_warmup = 0
    n_record = 1
    dt = 0.001
