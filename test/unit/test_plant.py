"""The nonlinear plant and its RK4 kernel against independent truths (docs/model.md).

Truths: the analytic 1-DOF transmissibility, the eigenvalues of the assembled M, K (scipy.linalg.eigh),
conservation of energy (potentials written here in closed form, including the Bekker integral), the
structure of RK4's error, the 3-D → 2-D reduction, and determinism.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from compactor_ros.config import load_config
from compactor_ros.errors import ModelError
from compactor_ros.model.geometry import (
    KIND_BEKKER,
    KIND_GROUND,
    KIND_LIN,
    KIND_SOIL,
    KIND_TYRE,
    build_vehicle,
    eigenfrequencies,
    linear_matrices,
    static_solve,
)
from compactor_ros.model.plant import Plant
from compactor_ros.model.seat import seat_params
from compactor_ros.sim.result import rms

QUIET = {"excitation.frequency_hz": 0.0}


def _cfg(**ov):
    return load_config(overrides=ov)


def _undamped(cfg, model):
    """Vehicle with every damper removed; c_es → ∞ freezes the soil's elastic layer (soil = k_ps spring)."""
    vm = static_solve(build_vehicle(cfg, model))
    for el in vm.elements:
        el.c = 0.0
        el.ch = 0.0
        if el.kind == KIND_SOIL:
            el.params["c_es"] = np.inf
    return vm


def _undamped_seat(cfg):
    return dataclasses.replace(seat_params(cfg, "passive"), c_s=0.0, stop_c=0.0)


def _energy(p: Plant) -> float:
    """Kinetic + potential energy (gravity, preloaded springs, soil, Bekker) of the undamped plant [J]."""
    vm = p.vehicle
    n = vm.n
    q, v = p.y[:n], p.y[n:2 * n]
    E = 0.5 * v @ vm.M @ v - vm.gravity @ q  # gravity of every body incl. the seat: V = −Gᵀq
    for el in vm.elements:
        d = el.row @ q
        pp = el.params
        if el.kind in (KIND_LIN, KIND_TYRE):  # preloaded linear spring: ∫(f0 + k d) dd
            E += el.f0 * d + 0.5 * el.k * d * d
        elif el.kind == KIND_SOIL:  # plastic spring with the layer frozen at δ_e0: ½ k_ps (δ − δ_e0)²
            s0, de = pp["s0"], pp["delta_e0"]
            E += 0.5 * pp["k_ps"] * ((s0 - d - de) ** 2 - (s0 - de) ** 2)
        elif el.kind == KIND_BEKKER:  # ∫ F_B ds with F_B = C s^((2n+1)/2) (Bekker 1969, Wong 2001 ch. 2)
            C = (3 - pp["n"]) / 3 * (pp["k_c"] + pp["width"] * pp["k_phi"]) * np.sqrt(pp["diameter"])
            m = (2 * pp["n"] + 3) / 2
            E += pp["gain"] * C * ((pp["s0"] - d) ** m - pp["s0"] ** m) / m
        elif el.kind == KIND_GROUND:  # tyre ½ k δ² (+ Bekker ∫ F_B ds in parallel), δ = s0 − d
            s0 = pp["s0"]
            E += 0.5 * el.k * ((s0 - d) ** 2 - s0**2)
            C = (3 - pp["n"]) / 3 * (pp["k_c"] + pp["width"] * pp["k_phi"]) * np.sqrt(pp["diameter"])
            m = (2 * pp["n"] + 3) / 2
            E += pp["gain"] * C * ((s0 - d) ** m - s0**m) / m
    e = q[vm.seat_dof] - vm.seat_base_row @ q  # seat spring, preload m_s g (compression)
    E += -p.seat.mass * p.seat.g * e + 0.5 * p.seat.k_s * e * e
    return float(E)


def _zero_crossing_freq(x: np.ndarray, dt: float) -> float:
    s = np.signbit(x)
    i = np.flatnonzero(s[1:] != s[:-1])
    tz = (i + x[i] / (x[i] - x[i + 1])) * dt
    return (len(tz) - 1) / 2 / (tz[-1] - tz[0])


# ---------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("model", ["1d", "2d", "3d"])
@pytest.mark.parametrize("seat", ["passive", "nss"])
def test_static_equilibrium_is_at_rest(model, seat):
    p = Plant(_cfg(**QUIET, **{"run.model": model, "run.seat": seat, "run.duration_s": 1.0,
                               "run.warmup_s": 0.0}), terrain="flat")
    out = p.run_open()
    assert np.max(np.abs(out[1])) < 1e-9  # seat acceleration
    assert np.max(np.abs(out[2])) < 1e-9  # floor acceleration
    assert np.max(np.abs(out[3])) < 1e-12  # deflection
    assert out[6] == pytest.approx(p.seat.mass * p.seat.g, rel=1e-12)  # suspension carries the seat


def test_rig_transmissibility_matches_1dof_formula():
    cfg0 = _cfg()
    m, k, c = float(cfg0.seat.mass), float(cfg0.seat.passive.k_s), float(cfg0.seat.passive.c_s)
    fn = np.sqrt(k / m) / (2 * np.pi)
    for f in (0.5 * fn, fn, 2.0 * fn, 5.0):
        dur = round(max(4.0, 4.0 / f), 3)
        cfg = _cfg(**{"rig.kind": "sine", "rig.freq_hz": f, "rig.amp_ms2": 0.25, "run.seat": "passive",
                      "run.warmup_s": 20.0, "run.duration_s": dur})
        p = Plant(cfg)
        out = p.run_open()
        t, a_s, a_f = out[0], out[1], out[2]
        w = 2 * np.pi * f
        A = np.column_stack([np.sin(w * t), np.cos(w * t)])  # steady-state harmonic fit
        amp_s = np.linalg.norm(np.linalg.lstsq(A, a_s, rcond=None)[0])
        amp_f = np.linalg.norm(np.linalg.lstsq(A, a_f, rcond=None)[0])
        assert amp_f == pytest.approx(0.25, rel=1e-6)  # the prescribed floor
        T = np.sqrt((k**2 + (c * w) ** 2) / ((k - m * w**2) ** 2 + (c * w) ** 2))
        assert amp_s / amp_f == pytest.approx(T, rel=0.01), f
        assert p.stats()["end_stop_hits"] == 0


@pytest.mark.parametrize("model,contact", [("1d", "series"), ("2d", "series"), ("3d", "series"),
                                           ("2d", "rigid"), ("3d", "rigid"), ("2d", "parallel"),
                                           ("3d", "parallel")])
def test_free_vibration_frequencies_match_eigh(model, contact):
    # every wheel-ground reading (soil.wheel.contact): the simulated modes are the eigenvalues of the
    # assembled M, K (the rear-frame bounce among them)
    cfg = _cfg(**QUIET, **{"run.model": model, "run.duration_s": 5.0, "run.warmup_s": 0.0,
                           "soil.wheel.contact": contact})
    p = Plant(cfg, vehicle=_undamped(cfg, model), terrain="flat", seat=_undamped_seat(cfg))
    _, M, K, _ = linear_matrices(p.vehicle, soil="kps")  # c_es → ∞: the soil acts through k_ps
    f, phi = eigenfrequencies(M, K)
    q0 = phi @ np.ones(len(f))
    q0 *= 1e-4 / np.abs(q0).max()  # small: the Bekker law is linear to O(1e-3) here
    p.set_state(q0)
    n = p.vehicle.n
    Q = np.empty((p.n_record, n))
    for k in range(p.n_record):
        p.step(0.0)
        Q[k] = p.y[:n]
    eta = Q @ M @ phi  # modal coordinates
    f_sim = np.array([_zero_crossing_freq(eta[:, i], p.dt) for i in range(len(f))])
    assert f_sim == pytest.approx(f, rel=1e-4)


@pytest.mark.parametrize("contact", ["series", "rigid", "parallel"])
def test_energy_conserved_to_integrator_order(contact):
    errs = []
    for dt in (0.002, 0.001):
        cfg = _cfg(**QUIET, **{"run.model": "2d", "run.duration_s": 4.0, "run.warmup_s": 0.0,
                               "run.substeps": 1, "run.dt_exchange": dt, "soil.wheel.contact": contact})
        p = Plant(cfg, vehicle=_undamped(cfg, "2d"), terrain="flat", seat=_undamped_seat(cfg))
        _, M, K, _ = linear_matrices(p.vehicle, soil="kps")
        _, phi = eigenfrequencies(M, K)
        q0 = phi @ np.ones(phi.shape[1])
        q0 *= 2e-3 / np.abs(q0).max()
        p.set_state(q0)
        e0 = _energy(p)
        e_osc = 0.5 * q0 @ K @ q0
        dev = 0.0
        for _ in range(p.n_record):
            p.step(0.0)
            dev = max(dev, abs(_energy(p) - e0))
        errs.append(dev / e_osc)
    assert errs[1] < 1e-3
    assert errs[0] / errs[1] > 2**4 * 0.9  # RK4: at least 4th order (≈ 2^5 for near-linear oscillators)


def test_halving_the_step_changes_seat_rms_little():
    r = []
    for sub in (10, 20):
        cfg = _cfg(**{"run.model": "3d", "run.seat": "passive", "run.duration_s": 20.0, "run.warmup_s": 2.0,
                      "run.substeps": sub})
        r.append(rms(Plant(cfg).run_open()[1]))
    assert r[1] == pytest.approx(r[0], rel=0.005)


def test_3d_symmetric_reduces_to_2d():
    sym = {"vehicle.geometry.b1": 0.0, "vehicle.geometry.b3": 0.7, "terrain.tracks": "identical",
           "run.duration_s": 4.0, "run.warmup_s": 0.0}
    o2 = Plant(_cfg(**sym, **{"run.model": "2d"})).run_open()
    o3 = Plant(_cfg(**sym, **{"run.model": "3d"})).run_open()
    scale = np.abs(o2[1]).max()
    assert scale > 0.1
    assert np.max(np.abs(o3[1] - o2[1])) < 1e-9 * scale  # seat acceleration
    assert np.max(np.abs(o3[3] - o2[3])) < 1e-9 * np.abs(o2[3]).max()  # deflection


@pytest.mark.parametrize("model", ["1d", "2d", "3d"])
def test_base_case_excitation_keeps_drum_in_contact(model):
    # docs/model.md (drum on soil): at 35 Hz the drum is mass-controlled, the dynamic soil force is far below
    # the preload
    p = Plant(_cfg(**{"run.model": model, "run.duration_s": 2.0, "run.warmup_s": 0.0}), terrain="flat")
    p.run_open()
    st = p.stats()
    assert st["drum_contact_lost_frac"] == 0.0
    static = min(el.params["W"] for el in p.vehicle.elements if el.kind == KIND_SOIL)
    assert st["min_drum_soil_force_n"] > 0.5 * static


def test_1d_base_case_with_terrain_stays_in_contact():
    p = Plant(_cfg(**{"run.model": "1d"}))  # 60 s + 10 s warm-up, class D terrain, 35 Hz
    p.run_open()
    assert p.stats()["drum_contact_lost_frac"] == 0.0


def test_stiff_soil_makes_the_drum_hop():
    # k_L = ε k_es ≈ 80 MN/m with ε kept at 0.34 (k_es and k_ps scaled together)
    s = 80e6 / (0.34 * 12.5e6)
    for model in ("1d", "3d"):
        cfg = _cfg(**{"run.model": model, "run.duration_s": 2.0, "run.warmup_s": 0.0,
                      "soil.drum.k_es": 12.5e6 * s, "soil.drum.k_ps": 6.44e6 * s,
                      "run.substeps": 10})  # the stiff layer (tau 0.2 ms) needs dt <= 0.49 ms
        p = Plant(cfg, terrain="flat")
        p.run_open()
        st = p.stats()
        assert st["drum_contact_lost_frac"] > 0.01
        assert st["min_drum_soil_force_n"] == 0.0


def test_per_exchange_stepping_equals_whole_run_bit_for_bit():
    cfg = _cfg(**{"run.model": "3d", "run.seat": "nss", "run.duration_s": 1.5, "run.warmup_s": 0.5})
    p = Plant(cfg)
    whole = p.run_open()
    m0 = p.reset()
    assert m0.t == 0.0
    rows = []
    for k in range(p.n_total - 1):
        m = p.step(0.0)
        if k + 1 >= p.n_warmup:
            rows.append([m.t, m.seat_acc, m.floor_acc, m.e, m.ec, m.seat_vel, m.force, m.u])
    stepped = np.array(rows).T
    assert np.array_equal(stepped, whole[:, :stepped.shape[1]])
    # times are integer nanoseconds / 1e9, exactly as the node graph stamps them
    k = np.arange(p.n_warmup, p.n_warmup + stepped.shape[1])
    assert np.array_equal(stepped[0], (k * p.dt_ns) / 1e9)
    # reset reproduces a fresh run
    p.reset()
    again = p.run_open()
    assert np.array_equal(again, whole)


def test_seed_determinism():
    base = {"run.model": "2d", "run.duration_s": 1.0, "run.warmup_s": 0.5}
    a = Plant(_cfg(**base, **{"run.seed": 7})).run_open()
    b = Plant(_cfg(**base, **{"run.seed": 7})).run_open()
    c = Plant(_cfg(**base, **{"run.seed": 8})).run_open()
    assert np.array_equal(a, b)
    assert not np.allclose(a[1], c[1])


def test_nss_outside_validity_raises_model_error():
    cfg = _cfg(**{"rig.kind": "sine", "rig.freq_hz": 1.0, "rig.amp_ms2": 20.0, "run.seat": "nss",
                  "run.duration_s": 2.0, "run.warmup_s": 0.0})
    seat = dataclasses.replace(seat_params(cfg, "nss"), stop_k=0.0, stop_c=0.0)  # no end-stops
    p = Plant(cfg, seat=seat)
    with pytest.raises(ModelError, match="NSS"):
        p.run_open()
    p.reset()
    with pytest.raises(ModelError, match="validity"):
        for _ in range(p.n_total):
            p.step(0.0)


def test_command_enters_with_minus_sign():
    # eq. 18 convention: m_s z̈_s = … − u_c; at rest a command u pushes the seat down by u / m_s
    p = Plant(_cfg(**QUIET, **{"run.model": "1d", "run.duration_s": 1.0, "run.warmup_s": 0.0}),
              terrain="flat")
    p.reset()
    u = 50.0
    m = p.step(u)
    assert m.u == u
    assert m.seat_acc == pytest.approx(-u / p.seat.mass, rel=0.01)
    assert m.e < 0


def test_terrain_bump_reaches_drum_then_wheels_after_wheelbase_delay():
    # a long, smooth bump on the right track at 1 km/h: the response is quasi-static, so the right drum end
    # and the right wheel hub rise by about the bump height when they pass it, L / v0 apart (docs/model.md
    # (terrain))
    from compactor_ros.model.terrain import make_tracks

    cfg = _cfg(**QUIET, **{"run.model": "3d", "run.duration_s": 20.0, "run.warmup_s": 0.0,
                           "soil.wheel.contact": "series",
                           "operation.speed_kmh": 1.0})
    v0 = 1.0 / 3.6
    base = make_tracks(cfg, 0, 10.0, v0, 2.86)
    x = base.x0 + base.dx * np.arange(base.q.shape[1])
    xb, hb = 2.0, 0.01
    q = np.zeros_like(base.q)
    q[0] = hb * np.exp(-0.5 * ((x - xb) / 0.5) ** 2)
    p = Plant(cfg, terrain=dataclasses.replace(base, q=q))
    vm = p.vehicle
    zt1 = np.zeros(vm.n)
    zt1[vm.index("z_t1")] = 1.0
    rows = np.array([vm.element("soil1").row, vm.element("tyre1").row + zt1, vm.element("soil2").row])
    hist = np.empty((p.n_record, 3))
    for k in range(p.n_record):
        p.step(0.0)
        hist[k] = rows @ p.y[:vm.n]
    t = (np.arange(1, p.n_record + 1) * p.dt_ns) / 1e9
    assert t[np.argmax(hist[:, 0])] == pytest.approx(xb / v0, abs=0.15)  # right drum end
    assert t[np.argmax(hist[:, 1])] == pytest.approx((xb + vm.wheelbase) / v0, abs=0.15)  # right wheel hub
    assert hist[:, 0].max() == pytest.approx(hb, rel=0.1)
    assert hist[:, 1].max() == pytest.approx(hb, rel=0.1)
    assert hist[:, 0].max() > 3 * np.abs(hist[:, 2]).max()  # the left drum end stays low (roll)


def test_rig_floor_window_does_not_change_results():
    class SmallWindow(Plant):
        FLOOR_WINDOW = 777  # the floor motion is sampled in windows of exchanges (bounded memory)

    cfg = _cfg(**{"rig.kind": "sweep", "run.duration_s": 3.0, "run.warmup_s": 0.5, "run.seat": "nss"})
    a = Plant(cfg).run_open()
    p = SmallWindow(cfg)
    assert p.floor.shape[1] == 2 * p.substeps * 777 + 1
    b = p.run_open()
    assert np.array_equal(a, b)
    p.reset()
    for _ in range(1000):
        p.step(0.0)
    assert np.array_equal(p.y, _replay(cfg, 1000))


def _replay(cfg, n):
    p = Plant(cfg)
    for _ in range(n):
        p.step(0.0)
    return p.y.copy()


def test_unstable_substep_is_a_config_error():
    from compactor_ros.errors import ConfigError

    with pytest.raises(ConfigError, match=r"run\.substeps"):
        Plant(_cfg(**{"run.substeps": 1, "run.dt_exchange": 0.01}))


@pytest.mark.parametrize("model", ["1d", "3d"])
def test_drum_35hz_amplitude_matches_linear_frequency_response(model):
    # independent truth: (K − ω²M + iωC) X = F_e with the soil as the complex stiffness of k_ps in series with
    # (k_es + iω c_es) (docs/model.md (drum on soil)); docs/model.md (drum on soil) also quotes ≈ 0.95 mm for
    # the base case
    cfg = _cfg(**{"run.model": model, "run.duration_s": 2.0, "run.warmup_s": 3.0})
    vm = static_solve(build_vehicle(cfg, model))
    for el in vm.elements:
        el.ch = 0.0  # the quadratic mount damping has no linear counterpart
    p = Plant(cfg, vehicle=vm, terrain="flat")
    iz = vm.index("z_d")
    z = []
    for k in range(p.n_total - 1):
        p.step(0.0)
        if k + 1 >= p.n_warmup:
            z.append(p.y[iz])
    t = np.arange(p.n_warmup, p.n_warmup + len(z)) * p.dt
    w = 2 * np.pi * float(cfg.excitation.frequency_hz)
    A = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t), t])
    c = np.linalg.lstsq(A, np.array(z), rcond=None)[0]
    amp = np.hypot(c[0], c[1])
    _, M, K, C = linear_matrices(vm, soil="kL")
    Kd = K.astype(complex)
    for el in vm.elements:
        if el.kind == KIND_SOIL:
            pp = el.params
            kv = pp["k_es"] + 1j * w * pp["c_es"]
            Kd += (pp["k_ps"] * kv / (pp["k_ps"] + kv) - pp["k_ps"] * pp["k_es"] / (pp["k_ps"] + pp["k_es"])
                   ) * np.outer(el.row, el.row)
    X = np.linalg.solve(Kd - w**2 * M + 1j * w * C, vm.exc_row * float(cfg.excitation.me_e) * w**2)
    assert amp == pytest.approx(abs(X[iz]), rel=0.015)
    assert amp == pytest.approx(0.95e-3, rel=0.03)


# ---- seat friction (docs/model.md, seat friction) -------------------------------------------------------
def test_friction_dissipates_energy_balance_in_free_decay():
    # seat on a resting rig floor, released with a velocity: E = ½ m ż² + ½ k e² never grows, and what it
    # loses equals ∫ (c ė² + F_c ė tanh(ė/v_eps)) dt (trapezoid on the 1 kHz samples; RK4 error far below)
    f_c, v_eps = 40.0, 0.01
    cfg = _cfg(**{"rig.kind": "sine", "rig.amp_ms2": 0.0, "run.seat": "passive", "run.warmup_s": 0.0,
                  "run.duration_s": 4.0, "seat.friction.force": f_c, "seat.friction.v_eps": v_eps,
                  "seat.end_stop.clearance": 0.08})
    p = Plant(cfg)
    k, c, m = p.seat.k_s, p.seat.c_s, p.seat.mass
    meas = [p.set_state(qd=np.array([0.4]))]
    for _ in range(p.n_record):
        meas.append(p.step(0.0))
    e = np.array([x.e for x in meas])
    ed = np.array([x.ec for x in meas])
    assert np.max(np.abs(e)) < 0.08  # no end-stop contact: only damper and friction dissipate
    E = 0.5 * m * ed**2 + 0.5 * k * e**2
    assert np.all(np.diff(E) <= 1e-9 * E[0])  # never adds energy
    power = c * ed**2 + f_c * ed * np.tanh(ed / v_eps)
    assert np.all(power >= 0.0)
    diss = np.sum(0.5 * (power[1:] + power[:-1])) * p.dt
    assert E[0] - E[-1] == pytest.approx(diss, rel=2e-3)
    assert E[-1] < 0.01 * E[0]
    # friction does part of the work: the run without it keeps more energy at the same time
    p0 = Plant(cfg.with_overrides({"seat.friction.force": 0.0}))
    p0.set_state(qd=np.array([0.4]))
    for _ in range(300):
        m0 = p0.step(0.0)
    assert 0.5 * m * m0.ec**2 + 0.5 * k * m0.e**2 > E[300]


@pytest.mark.parametrize("seat", ["passive", "nss"])
def test_friction_opposes_relative_motion_at_every_sample_of_a_vehicle_run(seat):
    # the friction force recovered from the recorded suspension force opposes ė at every sample
    f_c = 50.0
    cfg = _cfg(**{"run.model": "3d", "run.seat": seat, "run.duration_s": 4.0, "run.warmup_s": 1.0,
                  "seat.friction.force": f_c})
    p = Plant(cfg)
    out = p.run_open()
    s = p.seat
    e, ed, force = out[3], out[4], out[6]
    from compactor_ros.model.seat import seat_force

    no_fric = dataclasses.replace(s, friction_force=0.0)
    f_rest = np.array([seat_force(a, b, *no_fric.force_args()) for a, b in zip(e, ed, strict=True)])
    f_fric = -(force - s.mass * s.g - f_rest)  # force = F_rest − F_f + m g  (u = 0)
    assert np.all(f_fric * ed >= -1e-9)  # friction force on the seat, −F_f, has power ≤ 0
    assert np.max(np.abs(f_fric)) <= f_c * (1 + 1e-9)
    assert np.max(np.abs(f_fric)) > 0.5 * f_c  # and it is there


# ---- the road does not depend on the run (docs/model.md, terrain) --------------------------------------
def test_road_and_seat_signal_independent_of_duration():
    # same seed: a 30 s run is the first 30 s of the 60 s run, to the last bit (road and seat signal)
    base = {"run.model": "2d", "run.warmup_s": 2.0, "run.seed": 3}
    short = Plant(_cfg(**base, **{"run.duration_s": 30.0}))
    long = Plant(_cfg(**base, **{"run.duration_s": 60.0}))
    n = short.tracks.q.shape[1]
    assert np.array_equal(short.tracks.q, long.tracks.q[:, :n])
    a, b = short.run_open(), long.run_open()
    assert np.array_equal(a, b[:, : a.shape[1]])
    # another speed: the same heights at the same places
    fast = Plant(_cfg(**base, **{"run.duration_s": 30.0, "operation.speed_kmh": 6.0}))
    x = np.linspace(-2.0, 30.0, 1001)
    for j in (0, 1):
        np.testing.assert_allclose(fast.tracks.height(j, x), long.tracks.height(j, x), rtol=0, atol=1e-15)
