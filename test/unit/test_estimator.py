"""DeflectionEstimator vs analytic truth: sine relative motion, bias rejection, noise variance, 1-DOF seat."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, signal

from compactor_ros.config import load_config
from compactor_ros.errors import ConfigError
from compactor_ros.sensing.estimator import DeflectionEstimator, design_response

FC = 0.1  # Hz


def fit_sine(t: np.ndarray, y: np.ndarray, f: float) -> complex:
    """Least-squares complex amplitude C of y ≈ Im(C e^{j2πft}) = |C| sin(2πft + arg C)."""
    w = 2 * np.pi * f
    basis = np.column_stack([np.sin(w * t), np.cos(w * t)])
    (s, c), *_ = np.linalg.lstsq(basis, y, rcond=None)
    return complex(s, c)


def jittered_stamps(rate: float, duration: float, jitter: float, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    n = int(duration * rate)
    return np.arange(n) / rate + rng.uniform(-jitter, jitter, n) / rate


def _fade(t: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """g = sin²(πt/2τ) for t < τ, then 1; with its first and second derivatives."""
    x = np.clip(t / tau, 0.0, 1.0)
    on = (t > 0) & (t < tau)
    g = np.sin(np.pi * x / 2) ** 2
    gd = np.where(on, np.pi / (2 * tau) * np.sin(np.pi * x), 0.0)
    gdd = np.where(on, (np.pi / tau) ** 2 / 2 * np.cos(np.pi * x), 0.0)
    return g, gd, gdd


@pytest.mark.parametrize(("rate", "f"), [(100.0, 0.5), (100.0, 4.0), (500.0, 1.5), (500.0, 4.0),
                                         (2000.0, 0.5), (2000.0, 4.0)])
def test_sine_matches_design_and_truth(rate, f):
    """e = E sin(ωt) → a_rel = −Eω² sin(ωt); jittered stamps (±30 % of dt)."""
    E = 0.01
    est = DeflectionEstimator(FC)
    t = jittered_stamps(rate, est.settle_s + 8.0, 0.3)
    w = 2 * np.pi * f
    # the motion starts from rest (e = ė = 0) under a smooth 2 s fade-in: e = E g(t) sin ωt;
    # the estimator cannot know an initial velocity, so a hard start would add a slow transient
    g, gd, gdd = _fade(t, 2.0)
    a_rel = E * ((gdd - g * w**2) * np.sin(w * t) + 2 * gd * w * np.cos(w * t))
    e_hat, ec_hat = est.estimate(t, a_rel)
    s = t >= est.settle_s
    c_e = fit_sine(t[s], e_hat[s], f) / E
    c_ec = fit_sine(t[s], ec_hat[s], f) / (E * w) / 1j  # ė = Eω cos = Im(jEω e^{jωt})
    h = complex(design_response(f, FC))
    # implementation = the designed filter; the remaining gap is the linear interpolation between
    # samples (first-order hold), whose gain is sinc²(f·dt)
    foh = np.sinc(f / rate) ** 2
    assert abs(c_e) == pytest.approx(abs(h) * foh, rel=2e-3)
    assert math.degrees(abs(np.angle(c_e / h))) < 0.3
    assert abs(c_ec) == pytest.approx(abs(h) * foh, rel=2e-3)
    assert math.degrees(abs(np.angle(c_ec / h))) < 0.3
    # against the true deflection: amplitude within 0.1 % (f ≥ 5 f_c), phase lead ≈ 2 f_c/f rad
    assert abs(c_e) == pytest.approx(1.0, abs=1e-3 + (1 - foh))
    lead = math.degrees(np.angle(c_e))
    assert 0 < lead < math.degrees(2.1 * FC / f) + 0.3
    # residual after removing the fitted sine: no drift; what is left is the linear-interpolation error
    # at jittered stamps, ~ a (ω dt)²/8 per sample, i.e. a small noise that grows as (ω dt)²
    resid = e_hat[s] - np.imag(c_e * E * np.exp(1j * w * t[s]))
    assert np.max(np.abs(resid)) < E * (2e-3 + 3 * (w / rate) ** 2)


def test_constant_bias_is_rejected():
    """A 0.05 m/s² offset between the two accelerometers gives zero e and ė in steady state."""
    est = DeflectionEstimator(FC)
    t = np.arange(0, 4 * est.settle_s, 0.002)
    f, E, b = 1.0, 0.005, 0.05
    w = 2 * np.pi * f
    e_hat, ec_hat = est.estimate(t, -E * w**2 * np.sin(w * t) + b, np.zeros_like(t))
    late = (t >= 3 * est.settle_s) & (t < 3 * est.settle_s + 10.0)  # whole periods
    # the sine averages out; an unfiltered double integrator's response would grow as b t²/2,
    # a 2nd-order high-pass would still leave b/ω_c² = 0.127 m
    assert abs(np.mean(e_hat[late])) < 2e-5
    assert abs(np.mean(ec_hat[late])) < 2e-5


def test_white_noise_variance_matches_analytic():
    """Std of e_hat from white acceleration noise = q·sqrt(∫|H_e(j2πf)|² df) (one-sided density q)."""
    rate, q = 500.0, 0.01  # m/s²/√Hz
    est = DeflectionEstimator(FC)
    rng = np.random.default_rng(7)
    n = int(300 * rate)
    t = np.arange(n) / rate
    a = rng.normal(0.0, q * math.sqrt(rate / 2), n)
    e_hat, ec_hat = est.estimate(t, a)
    w_c = 2 * np.pi * FC

    def h2(f, p):
        s = 1j * 2 * np.pi * f
        return abs(s**p / ((s + w_c) * (s**2 + w_c * s + w_c**2))) ** 2

    var_e = q**2 * integrate.quad(h2, 0, np.inf, args=(1,), limit=400)[0]
    var_ec = q**2 * integrate.quad(h2, 0, rate / 2, args=(2,), limit=400)[0]
    s = t > est.settle_s
    # ~300 s at a 0.1 Hz bandwidth: ~30 correlation times → ±20 % scatter on the std
    assert np.std(e_hat[s]) == pytest.approx(math.sqrt(var_e), rel=0.25)
    assert np.std(ec_hat[s]) == pytest.approx(math.sqrt(var_ec), rel=0.1)
    assert abs(np.mean(e_hat[s])) < 3 * math.sqrt(var_e) / math.sqrt(30)


def test_jittered_equals_regular_stamps():
    """Exact FOH discretisation: the same continuous motion sampled on different grids gives the same e."""
    f, E = 1.2, 0.01
    w = 2 * np.pi * f
    est = DeflectionEstimator(FC)
    t_reg = np.arange(0, 20, 0.001)
    t_jit = jittered_stamps(1000.0, 20, 0.45, seed=3)
    e_reg, _ = est.estimate(t_reg, -E * w**2 * np.sin(w * t_reg))
    e_jit, _ = est.estimate(t_jit, -E * w**2 * np.sin(w * t_jit))
    e_jit_on_reg = np.interp(t_reg, t_jit, e_jit)
    s = (t_reg > 1) & (t_reg < 19.9)
    assert np.max(np.abs(e_jit_on_reg[s] - e_reg[s])) < 1e-3 * E


def test_one_dof_seat_rms_error():
    """Passive seat (config seat.mass, k_s, c_s) on a random floor; truth from scipy.signal.lsim.

    Documented error vs corner: the estimate leads by ≈ 2 f_c/f at the seat resonance
    f_n = √(k/m)/2π ≈ 1.31 Hz, so the r.m.s. error is ≈ 2 f_c/f_n (≈ 15 % at 0.1 Hz).
    """
    cfg = load_config()
    m, k, c = cfg.seat.mass, cfg.seat.k_s, cfg.seat.c_s
    fs, T = 500.0, 50.0
    t = np.arange(0, T, 1 / fs)
    rng = np.random.default_rng(0)
    b, a = signal.butter(2, [0.5, 20.0], btype="band", fs=fs)
    af = signal.lfilter(b, a, rng.normal(0, 3.0, t.size)) + 2.0 * np.sin(2 * np.pi * 35 * t)
    # m ë + c ė + k e = −m a_floor
    sys = signal.StateSpace([[0, 1], [-k / m, -c / m]], [[0], [-1]], np.eye(2), np.zeros((2, 1)))
    _, y, _ = signal.lsim(sys, af, t)
    e_true, ec_true = y[:, 0], y[:, 1]
    a_seat = af + (-af - c / m * ec_true - k / m * e_true)
    f_n = math.sqrt(k / m) / (2 * math.pi)
    est = DeflectionEstimator(FC)
    e_hat, ec_hat = est.estimate(t, a_seat, af)
    s = t > est.settle_s
    rms = lambda x: float(np.sqrt(np.mean(x**2)))  # noqa: E731
    err_e = rms(e_hat[s] - e_true[s]) / rms(e_true[s])
    err_ec = rms(ec_hat[s] - ec_true[s]) / rms(ec_true[s])
    assert err_e < 1.3 * 2 * FC / f_n
    assert err_ec < 1.3 * 2 * FC / f_n
    # a lower corner is proportionally better (the error is the high-pass phase lead)
    est2 = DeflectionEstimator(FC / 2)
    e2, _ = est2.estimate(t, a_seat, af)
    s2 = t > est2.settle_s
    assert rms(e2[s2] - e_true[s2]) / rms(e_true[s2]) < 0.65 * err_e


def test_update_ignores_bad_samples_and_restarts_after_gap():
    est = DeflectionEstimator(FC, max_gap_s=0.05)
    for k in range(200):
        est.update(k * 0.001, 1.0 * math.sin(k * 0.05), 0.0)
    e0 = est.e
    assert est.update(0.2, math.nan, 0.0) == (e0, est.ec)
    assert est.update(0.1, 1.0, 0.0) == (e0, est.ec)  # stamp going back: ignored
    assert est.update(0.199, 1.0, 0.0) == (e0, est.ec)  # equal/older stamp ignored
    assert est.update(0.5, 1.0, 0.0) == (0.0, 0.0)  # gap > max_gap_s: restart from rest
    assert est.t0 == 0.5 and not est.settled(0.5) and est.settled(0.5 + est.settle_s)


@pytest.mark.parametrize("kw", [{"corner_hz": 0.0}, {"corner_hz": 5.0}, {"corner_hz": 0.1, "max_gap_s": 0.0}])
def test_bad_parameters(kw):
    with pytest.raises(ConfigError):
        DeflectionEstimator(**kw)


def test_from_config(tmp_path):
    schema = tmp_path / "s.yaml"
    schema.write_text("sensing:\n  estimator:\n    corner_hz: {value: 0.15, unit: Hz, tag: design}\n"
                      "    max_gap_s: {value: 0.2, unit: s, tag: design}\n"
                      "    init_s: {value: 1.0, unit: s, tag: design}\n")
    est = DeflectionEstimator.from_config(load_config(schema_path=schema))
    assert est.corner_hz == 0.15 and est.max_gap_s == 0.2
    with pytest.raises(ConfigError, match=r"nope\.corner_hz"):
        DeflectionEstimator.from_config(load_config(schema_path=schema), prefix="nope")


@pytest.mark.parametrize("seat", ["passive", "sac"])
def test_simulated_run_error_is_the_designed_filter(seat):
    """On a simulated 1-D run (compactor_ros.sim), e from seat_acc − floor_acc vs the plant's true e.

    The plant starts at static equilibrium (warm-up 0), as the estimator assumes. The r.m.s. error
    must equal the one predicted from the true e's spectrum and the analytic response,
    ε² = Σ P_e(f) |HP₃(j2πf) − 1|² / Σ P_e(f), i.e. it is all high-pass phase/amplitude error and no drift.
    """
    from compactor_ros.sim import simulate

    cfg = load_config(overrides=["run.model=1d", f"run.seat={seat}", "run.duration_s=60", "run.warmup_s=0"])
    res = simulate(cfg)
    fs = 1.0 / cfg.run.dt_exchange
    est = DeflectionEstimator(FC)
    e_hat, ec_hat = est.estimate(res.t, res.seat_acc, res.floor_acc)
    s = res.t - res.t[0] >= est.settle_s
    e, ec = res.e[s], res.ec[s]
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    err = rms(e_hat[s] - e) / rms(e)
    err_ec = rms(ec_hat[s] - ec) / rms(ec)
    f, p = signal.welch(e - e.mean(), fs=fs, nperseg=2**14)
    predicted = math.sqrt(np.sum(p * np.abs(design_response(np.maximum(f, 1e-6), FC) - 1) ** 2) / np.sum(p))
    fp, pp = signal.welch(ec - ec.mean(), fs=fs, nperseg=2**14)
    pred_ec = math.sqrt(np.sum(pp * np.abs(design_response(np.maximum(fp, 1e-6), FC) - 1) ** 2) / np.sum(pp))
    assert err == pytest.approx(predicted, rel=0.25)
    assert err_ec == pytest.approx(pred_ec, rel=0.25)
    assert err < 0.25 and err_ec < 0.2


def _rig_loop(seat: str, use_estimate: bool, T: float = 30.0, seed: int = 0):
    """Plant + controller at 1 kHz fed by two 500 Hz 'real' IMUs through SensorMonitor and estimator.

    This is the controller node's wall-clock path without ROS: stamps jittered by 40 µs, bias and
    noise on both IMUs (REP-145, +g), a 0.2 s NaN burst on the seat IMU at t = 10 s; the command is
    zero while a monitor is in FAULT or the estimator has not settled (``SeatInputs`` returns None),
    held between sensor samples; the controller is reset after the recovery.
    """
    from compactor_ros.model.plant import Plant
    from compactor_ros.sensing.faults import MonitorLimits
    from compactor_ros.sensing.inputs import SeatInputs
    from compactor_ros.sim.loop import make_seat_controller

    cfg = load_config(overrides=["run.model=1d", f"run.seat={seat}", f"run.duration_s={T}", "run.warmup_s=0"])
    plant, ctrl, g = Plant(cfg), make_seat_controller(cfg), cfg.gravity
    rng = np.random.default_rng(seed)
    sigma = 1.5e-3 * math.sqrt(250.0)  # 1.5e-3 m/s²/√Hz at 500 Hz
    lim = MonitorLimits(stale_after_s=0.05, saturation=16 * g, stuck_n=50, recover_after_n=25)
    inputs = SeatInputs(lim, DeflectionEstimator(FC))
    m, u = plant.reset(), 0.0
    acc, defl, us, safe, t_log, events = [], [], [], [], [], []
    for k in range(plant.n_record):
        if k % 2 == 0:
            ts = m.t + rng.normal(0.0, 40e-6)
            ys = m.seat_acc + g + 0.04 + rng.normal(0.0, sigma)
            yf = m.floor_acc + g - 0.03 + rng.normal(0.0, sigma)
            if 10.0 <= m.t < 10.2:
                ys = math.nan
            events += inputs.floor_imu(ts, yf, m.t)
            got, ev = inputs.seat_imu(ts, ys, m.t)
            events += ev + inputs.tick(m.t)
            if inputs.take_reset() and ctrl is not None:
                ctrl.reset()
            if ctrl is not None:
                if not use_estimate:
                    u = ctrl.update(m.t, m.e, m.ec, m.seat_vel)
                else:
                    u = 0.0 if got is None else ctrl.update(ts, got[0], got[1], m.seat_vel)
            safe.append(inputs.safe())
            t_log.append(m.t)
        acc.append(m.seat_acc)
        defl.append(m.e)
        us.append(u)
        m = plant.step(u)
    mons = [inputs.monitors["seat"], inputs.monitors["floor"]]
    return np.array(acc), np.array(defl), np.array(us), np.array(safe), np.array(t_log), mons, events


def test_closed_loop_on_real_sensor_stream_stays_bounded():
    """A noisy, biased, jittered 500 Hz sensor stream with a dropout drives the controller via e_hat."""
    a_p, e_p, *_ = _rig_loop("passive", False)
    a_s, e_s, u_s, safe, t_log, mons, events = _rig_loop("sac", True)
    late = slice(len(a_s) // 2, None)
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    # bounded: no blow-up, deflection within the passive seat's envelope plus 20 %
    assert np.all(np.isfinite(a_s)) and rms(a_s[late]) < 1.5 * rms(a_p[late])
    assert np.max(np.abs(e_s)) < 1.2 * np.max(np.abs(e_p))
    # the dropout: one episode on the seat IMU, none on the floor, safe (u = 0) during it, left after
    assert [len(m.episodes) for m in mons] == [1, 0]
    assert [e.what for e in events] == ["fault", "recovered"]  # logged once per episode
    ep = mons[0].episodes[0]
    assert 9.99 < ep.start_s < 10.01 and 10.2 < ep.end_s < 10.3
    in_fault = (t_log >= 10.0) & (t_log < 10.2)
    assert safe[in_fault].all() and not safe[t_log > 10.4].any()
    t_full = np.arange(len(u_s)) * 1e-3
    assert np.all(u_s[(t_full > 10.001) & (t_full < 10.2)] == 0.0)
    assert np.any(u_s[t_full > 16.0] != 0.0)  # active again once the estimator has settled (15.9 s)


def test_seat_inputs_sensor_mode_fault_episode():
    from compactor_ros.sensing.faults import MonitorLimits
    from compactor_ros.sensing.inputs import SeatInputs

    inputs = SeatInputs(MonitorLimits(stale_after_s=0.05, saturation=1.0, stuck_n=0, recover_after_n=5))
    got, events = [], []
    for k in range(200):
        t = k * 1e-3
        e = 0.01 * math.sin(7 * t) if not 80 <= k < 90 else math.nan
        val, ev = inputs.suspension(t, e, 0.07 * math.cos(7 * t))
        got.append(val)
        events += ev
        if k == 93:
            assert not inputs.take_reset()  # still recovering
    assert [e.what for e in events] == ["fault", "recovered"]
    assert all(v is not None for v in got[:80]) and all(v is None for v in got[80:94])
    assert all(v is not None for v in got[94:])
    assert got[100] == pytest.approx((0.01 * math.sin(0.7), 0.07 * math.cos(0.7)))
    assert inputs.take_reset() and not inputs.take_reset()  # once
    assert inputs.summary()["suspension"]["episodes"] == 1


def test_seat_inputs_estimate_mode_stale_floor():
    """A 0.2 s floor-IMU outage: one stale episode, passive until the restarted estimator settles again.

    (Bridging the gap is no option: a double integrator that misses 0.2 s of a 1.5 Hz motion carries a
    velocity error that decays only with 2/ω_c; the estimator restarts after ``max_gap_s`` instead.)
    """
    from compactor_ros.sensing.faults import FaultKind, MonitorLimits
    from compactor_ros.sensing.inputs import SeatInputs

    g, f, E = 9.81, 1.5, 0.005
    w = 2 * np.pi * f
    est = DeflectionEstimator(FC)
    inputs = SeatInputs(MonitorLimits(stale_after_s=0.05, saturation=160.0, stuck_n=0, recover_after_n=10),
                        est)
    t_gap = est.settle_s + 3.0
    t = np.arange(0, t_gap + 0.2 + est.settle_s + 6.0, 0.002)
    fade = np.clip(t / 2, 0, 1)
    e_true = E * fade * np.sin(w * t)
    a_rel = np.gradient(np.gradient(e_true, t), t)
    a_floor = 0.5 * np.sin(2 * np.pi * 35 * t)
    gap = (t > t_gap) & (t < t_gap + 0.2)  # the floor IMU goes silent
    out, events = [], []
    for k in range(t.size):
        if not gap[k]:
            events += inputs.floor_imu(t[k], a_floor[k] + g)
        val, ev = inputs.seat_imu(t[k], a_floor[k] + a_rel[k] + g)
        events += ev + inputs.tick(t[k])
        out.append(val)
    assert [e.what for e in events] == ["fault", "recovered"]
    assert events[0].episode.kind is FaultKind.STALE and events[0].stream == "/cab_floor/imu"
    assert inputs.take_reset()
    on = np.array([v is not None for v in out])
    assert not on[t < est.settle_s].any()
    assert on[(t > est.settle_s + 0.01) & (t < t_gap)].all()
    assert not on[(t > t_gap + 0.0031) & (t < t_gap + 0.2 + est.settle_s - 0.01)].any()  # 1.5 periods held
    late = t > t_gap + 0.2 + est.settle_s + 0.01
    assert on[late].all()
    err = max(abs(out[k][0] - e_true[k]) for k in np.flatnonzero(late))
    assert err < 2.2 * FC / f * E + 2e-4  # the phase-lead budget of the clean sine, again
