"""``compactor calibrate`` and the passive-seat diagnosis, against independent truth.

* Targets mode: targets computed from the textbook 1-DOF base-excitation transmissibility (seat rig,
  sine floor, linear seat) at a known k_s, c_s; the fit must recover them within the identifiability it
  reports.
* System identification: a bag made by an independent scipy 1-DOF simulation (solve_ivp of
  m z̈ = −k(z − z_f) − c(ż − ż_f) under a random multi-sine floor) with sensor noise; the fit must recover
  k_s and c_s within 3 %.
* One-line errors, exit 2: bad targets file, unknown key, non-estimate key, key without a range, key
  outside its range, bag without the floor topic.
* config/targets/paper.yaml carries exactly the paper's numbers held in study/reproduction/paper.py.
* Diagnosis: the 1-D eigenfrequencies, the seat's damping ratio c/(2√(km)), the transmissibility against
  scipy's frequency response, the linear-seat prediction of the rig.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy import signal
from scipy.integrate import solve_ivp

from compactor_ros.cli.main import main as cli_main
from compactor_ros.config import load_config
from compactor_ros.errors import ConfigError
from compactor_ros.study.calibration import diagnose
from compactor_ros.study.calibration.calibrate import calibrate_targets, param_specs
from compactor_ros.study.calibration.targets import load_targets, psd_peak
from compactor_ros.study.reproduction import paper as P

ROOT = Path(__file__).resolve().parents[2]
PAPER_TARGETS = ROOT / "config" / "targets" / "paper.yaml"
CALIBRATED = ROOT / "config" / "calibrated.yaml"


def _h(f, k, c, m):
    """|z̈_s / z̈_f| of the linear 1-DOF seat on a moving base (textbook)."""
    w = 2 * math.pi * f
    return abs(complex(k, c * w) / complex(k - m * w * w, c * w))


# --- targets mode ----------------------------------------------------------------------------------


def _rig_targets(tmp_path, k, c, m, freqs=(1.0, 2.0, 3.5), amp=0.4):
    cases = {
        f"sine_{f:g}": {
            "model": "1d",
            "seat": "passive",
            "overrides": {"rig.kind": "sine", "rig.freq_hz": f, "rig.amp_ms2": amp},
        }
        for f in freqs
    }
    doc = {
        "seeds": 1,
        "overrides": {"run.duration_s": 4.0, "run.warmup_s": 4.0, "seat.friction.force": 0.0},
        "cases": cases,
        "targets": [
            {
                "case": n,
                "metric": "a_rms",
                "value": amp / math.sqrt(2) * _h(f, k, c, m),
                "weight": 1.0,
                "source": "1-DOF transmissibility",
            }
            for n, f in zip(cases, freqs, strict=True)
        ],
    }
    p = tmp_path / "targets.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def test_calibration_recovers_a_known_seat_from_analytic_targets(tmp_path):
    cfg = load_config()
    m = float(cfg.get("seat.mass"))
    k_true, c_true = 11000.0, 450.0
    tg = load_targets(_rig_targets(tmp_path, k_true, c_true, m), cfg)
    res = calibrate_targets(
        cfg,
        tg,
        ["seat.passive.k_s", "seat.passive.c_s"],
        workers=2,
        maxiter=3,
        popsize=4,
        polish=8,
        transmissibility=False,
    )
    ident = res["identifiability"]
    assert all(ident["identifiable"].values())
    for key, truth in (("seat.passive.k_s", k_true), ("seat.passive.c_s", c_true)):
        err = abs(res["params"][key] - truth)
        # within what the fit says it can resolve (targets known to 2 %), and 2 % absolutely
        assert err <= 3 * ident["sd"][key] + 1e-9, (key, res["params"][key], ident["sd"][key])
        assert err <= 0.02 * truth, (key, res["params"][key])
        lo, hi = res["bounds"][key]
        assert lo <= res["params"][key] <= hi
    assert res["residual"]["cost"] < res["residual"]["cost_initial"]
    assert {"params", "initial", "bounds", "residual", "targets", "evaluations", "wall_s"} <= set(res)
    assert all(abs(t["error_pct"]) < 1.0 for t in res["targets"])  # rig end-stops untouched: linear seat


def test_fit_is_deterministic_for_a_seed(tmp_path):
    cfg = load_config()
    tg = load_targets(
        _rig_targets(tmp_path, 9000.0, 600.0, float(cfg.get("seat.mass")), freqs=(1.5, 3.0)), cfg
    )
    runs = [
        calibrate_targets(
            cfg,
            tg,
            ["seat.passive.k_s"],
            workers=w,
            maxiter=2,
            popsize=3,
            polish=2,
            seed=3,
            transmissibility=False,
        )
        for w in (1, 2)
    ]
    assert runs[0]["params"] == runs[1]["params"]
    assert runs[0]["evaluations"] == runs[1]["evaluations"]


def test_cli_targets_mode_json_out_and_report(tmp_path, capsys):
    cfg = load_config()
    tp = _rig_targets(tmp_path, 13000.0, 700.0, float(cfg.get("seat.mass")), freqs=(1.5, 3.0))
    out = tmp_path / "fit.yaml"
    rc = cli_main(["calibrate", "--targets", str(tp), "--params", "seat.passive.k_s", "--maxiter", "0",
                   "--workers", "1", "--json", "--no-progress", "--out", str(out), "--report",
                   str(tmp_path / "rep"), "--set", "seat.mass=85", "--set", "run.warmup_s=3"])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    assert {"params", "initial", "bounds", "residual", "targets", "evaluations", "wall_s"} <= set(res)
    assert res["bounds"]["seat.passive.k_s"] == list(cfg.param("seat.passive.k_s").range)
    assert res["initial"]["seat.passive.k_s"] == cfg.get("seat.passive.k_s")
    assert res["params"]["seat.passive.k_s"] == pytest.approx(13000.0, rel=0.02)  # polish alone suffices
    assert load_config(out).get("seat.passive.k_s") == pytest.approx(res["params"]["seat.passive.k_s"])
    assert "# fitted-quantities: 1d/passive/a_rms" in out.read_text()
    # a shortened warm-up given for the fit is not carried into the fitted machine's config
    assert load_config(out).get("run.warmup_s") == cfg.get("run.warmup_s")
    md = (tmp_path / "rep" / "REPORT.md").read_text()
    assert "Targets: value, start and fit" in md and (tmp_path / "rep" / "parameters.png").exists()


def test_psd_peak_refines_between_bins():
    df = 0.1
    f = np.arange(0, 5, df)
    true = 1.93
    g = np.exp(-(((f - true) / 0.3) ** 2))  # a parabola in log near the top: the refinement is close
    fp, gp = psd_peak(f, g)
    assert abs(fp - true) < 0.2 * df
    assert gp == pytest.approx(1.0, abs=0.01)


# --- system identification from a synthetic bag ------------------------------------------------------


def _write_imu_bag(path, t, a_floor, a_seat, g, storage=None):
    """The project's BagWriter, or with ``storage`` ('mcap' / 'sqlite3') rosbags' Writer: another library;
    'csv' / 'csv-nog': a CSV file ``path`` of the same samples (with / without gravity)."""
    if storage in ("csv", "csv-nog"):
        add = g if storage == "csv" else 0.0
        with open(path, "w") as fh:
            fh.write("t [s],floor_acc,seat_acc\n")
            for ti, af, as_ in zip(t, a_floor, a_seat, strict=True):
                ns = round(ti * 1e9)
                fh.write(f"{ns // 10**9}.{ns % 10**9:09d},{float(af) + add!r},{float(as_) + add!r}\n")
        return
    if storage is not None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        from test.unit.test_bag_reader import IMU, TS, _imu

        plugin = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}[storage]
        with Writer(path, version=9, storage_plugin=plugin) as w:
            con = {k: w.add_connection(f"/{k}/imu", IMU, typestore=TS) for k in ("cab_floor", "seat")}
            for ti, af, as_ in zip(t, a_floor, a_seat, strict=True):
                ns = round(ti * 1e9)
                for k, a in (("cab_floor", af), ("seat", as_)):
                    w.write(con[k], ns, TS.serialize_cdr(_imu(ns, a + g, k), IMU))
        return
    from compactor_ros.bag.simbag import cdr_imu
    from compactor_ros.bag.writer import BagWriter

    with BagWriter(path) as w:
        w.add_topic("/cab_floor/imu", "sensor_msgs/msg/Imu")
        w.add_topic("/seat/imu", "sensor_msgs/msg/Imu")
        for ti, af, as_ in zip(t, a_floor, a_seat, strict=True):
            ns = round(ti * 1e9)
            w.write("/cab_floor/imu", cdr_imu(ns, "cab_floor", af + g), ns)
            w.write("/seat/imu", cdr_imu(ns, "seat", as_ + g), ns)


def _synthetic_bag(path, k, c, m, g, seed=7, duration=24.0, fs=500.0, noise=0.02, storage=None):
    """Independent truth: scipy's solve_ivp of the 1-DOF seat under a random multi-sine floor."""
    rng = np.random.default_rng(seed)
    fr = np.linspace(0.6, 8.0, 25)
    amp = 0.12 / (1 + fr / 2.0) * (1 + 0.2 * rng.standard_normal(fr.size))  # floor acceleration [m/s²]
    ph = rng.uniform(0, 2 * np.pi, fr.size)
    w = 2 * np.pi * fr

    def floor(t):
        s, co = np.sin(np.multiply.outer(t, w) + ph), np.cos(np.multiply.outer(t, w) + ph)
        return (-(s * amp / w**2).sum(-1), -(co * amp / w).sum(-1), (s * amp).sum(-1))  # z, v, a

    def rhs(t, y):
        zf, vf, _ = floor(np.asarray(t))
        return [y[1], (-k * (y[0] - zf) - c * (y[1] - vf)) / m]

    z0, v0, _ = floor(np.asarray(0.0))
    t = np.arange(0.0, duration, 1.0 / fs)
    sol = solve_ivp(
        rhs, (0, duration), [float(z0), float(v0)], t_eval=t, rtol=1e-10, atol=1e-12, method="DOP853"
    )
    zf, vf, af = floor(t)
    a_seat = (-k * (sol.y[0] - zf) - c * (sol.y[1] - vf)) / m
    _write_imu_bag(
        path, t, af + noise * rng.standard_normal(t.size), a_seat + noise * rng.standard_normal(t.size), g,
        storage,
    )


def test_system_identification_recovers_k_and_c_from_an_independent_1dof_bag(tmp_path, capsys):
    cfg = load_config()
    m, g = float(cfg.get("seat.mass")), float(cfg.get("gravity"))
    k_true, c_true = 12500.0, 520.0
    bag = tmp_path / "seat_bag"
    _synthetic_bag(bag, k_true, c_true, m, g)
    out = tmp_path / "fit.yaml"
    rc = cli_main(
        [
            "calibrate",
            "--bag",
            str(bag),
            "--params",
            "seat.passive.k_s,seat.passive.c_s",
            "--set",
            "seat.friction.force=0",
            "--workers",
            "2",
            "--maxiter",
            "3",
            "--popsize",
            "4",
            "--json",
            "--no-progress",
            "--out",
            str(out),
            "--report",
            str(tmp_path / "rep"),
        ]
    )
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    assert res["params"]["seat.passive.k_s"] == pytest.approx(k_true, rel=0.03)
    assert res["params"]["seat.passive.c_s"] == pytest.approx(c_true, rel=0.03)
    assert res["r2"]["fitted"] > 0.95 and res["r2"]["fitted"] > res["r2"]["initial"]
    # --out is a config that --config loads, with the fitted values
    fitted = load_config(out)
    assert fitted.get("seat.passive.k_s") == pytest.approx(res["params"]["seat.passive.k_s"])
    assert (tmp_path / "rep" / "REPORT.md").exists() and (tmp_path / "rep" / "transmissibility.png").exists()


# --- one-line errors ---------------------------------------------------------------------------------


def _err(capsys, argv):
    rc = cli_main(argv)
    err = capsys.readouterr().err.strip()
    return rc, err


@pytest.mark.parametrize(
    "params,needle",
    [
        ("seat.no_such_key", "seat.no_such_key"),
        ("seat.k_s", "tagged 'paper'"),  # Table 7: a paper value, not an estimate
        ("terrain.f_max_hz", "no documented range"),  # an estimate with limits only
        # estimates the fitted cases never use (no SAC case; the NSS preload re-balanced for the driver)
        ("controller.lag_s", "no effect in the fitted runs: no controller on this seat"),
        ("seat.nss.m_adj", "no effect in the fitted runs: seat.nss.preload is 'adjusted'"),
    ],
)
def test_bad_params_are_one_line_errors(capsys, params, needle):
    rc, err = _err(capsys, ["calibrate", "--targets", str(PAPER_TARGETS), "--params", params, "--no-report"])
    assert rc == 2 and needle in err and len(err.splitlines()) == 1, err


@pytest.mark.parametrize("argv", [["--seed", "-1"], ["--seed", str(2**32)], ["--popsize", "0"],
                                  ["--maxiter", "-1"]])
def test_bad_optimiser_options_are_one_line_errors(capsys, argv):
    rc, err = _err(capsys, ["calibrate", "--targets", str(PAPER_TARGETS), "--params", "seat.friction.force",
                            "--no-report", *argv])
    assert rc == 2 and len(err.splitlines()) == 1
    assert err.startswith(f"compactor calibrate: error: {argv[0]}:"), err


def test_a_start_value_outside_the_range_is_refused():
    cfg = load_config(overrides={"vehicle.articulation.k_penalty": 1e9})
    with pytest.raises(ConfigError, match="no documented range"):
        param_specs(cfg, ["vehicle.articulation.k_penalty"])
    p = cfg.param("seat.end_stop.c")
    assert p.range is not None
    # a key whose value is outside its range: forge the schema limits wider than the range
    cfg2 = load_config(overrides={"seat.passive.k_s": 15000.0})
    from dataclasses import replace

    params = dict(cfg2.params)
    params["seat.passive.k_s"] = replace(params["seat.passive.k_s"], limits=(1000.0, 90000.0))
    from compactor_ros.config import Config

    wide = Config({**cfg2.flat(), "seat.passive.k_s": 40000.0}, params, "test")
    with pytest.raises(ConfigError, match="outside its range"):
        param_specs(wide, ["seat.passive.k_s"])


@pytest.mark.parametrize(
    "text,needle",
    [
        ("cases: [1, 2", "not valid YAML"),
        (
            "cases: {a: {model: 4d, seat: passive}}\ntargets: [{case: a, metric: a_rms, value: 1}]",
            "model '4d'",
        ),
        ("cases: {a: {model: 1d, seat: passive}}\ntargets: [{case: b, metric: a_rms, value: 1}]", "case 'b'"),
        (
            "cases: {a: {model: 1d, seat: passive}}\ntargets: [{case: a, metric: vdv2, value: 1}]",
            "metric 'vdv2'",
        ),
        ("cases: {a: {model: 1d, seat: passive}}\ntargets: [{case: a, metric: a_rms, value: -1}]", "> 0"),
        (
            "cases: {a: {model: 1d, seat: passive}}\n"
            "targets: [{case: a, metric: a_rms, value: 1, weight: 0}]",
            "nothing to fit",
        ),
        (
            "cases: {a: {model: 1d, seat: passive, overrides: {seat.nope: 1}}}\n"
            "targets: [{case: a, metric: a_rms, value: 1}]",
            "case a: overrides: unknown parameter 'seat.nope'",
        ),
        (  # the file's own section is named, not the command line's --set
            "overrides: {run.nope: 1}\ncases: {a: {model: 1d, seat: passive}}\n"
            "targets: [{case: a, metric: a_rms, value: 1}]",
            ": overrides: unknown parameter 'run.nope'",
        ),
    ],
)
def test_bad_targets_files_are_one_line_errors(tmp_path, capsys, text, needle):
    p = tmp_path / "t.yaml"
    p.write_text(text)
    rc, err = _err(capsys, ["calibrate", "--targets", str(p), "--params", "seat.passive.k_s", "--no-report"])
    assert rc == 2 and needle in err and str(p) in err and len(err.splitlines()) == 1, err


def test_missing_targets_file_and_bag_without_floor_topic(tmp_path, capsys):
    rc, err = _err(
        capsys, ["calibrate", "--targets", str(tmp_path / "nope.yaml"), "--params", "seat.passive.k_s"]
    )
    assert rc == 2 and "nope.yaml" in err and len(err.splitlines()) == 1
    from compactor_ros.bag.simbag import cdr_imu
    from compactor_ros.bag.writer import BagWriter

    bag = tmp_path / "seat_only"
    with BagWriter(bag) as w:
        w.add_topic("/seat/imu", "sensor_msgs/msg/Imu")
        for i in range(10):
            w.write("/seat/imu", cdr_imu(i * 10**6, "seat", 9.81), i * 10**6)
    rc, err = _err(capsys, ["calibrate", "--bag", str(bag), "--params", "seat.passive.k_s", "--no-report"])
    assert rc == 2 and "/cab_floor/imu" in err and len(err.splitlines()) == 1, err


# --- the shipped paper targets -------------------------------------------------------------------------


def test_paper_targets_are_the_papers_numbers():
    tg = load_targets(PAPER_TARGETS, load_config())
    by = {t.label: t for t in tg.targets}
    for m in P.MODELS:
        assert by[f"sps_{m}.psd_peak_hz"].value == P.TABLE6[m]["psd_peak_hz"].value
        assert by[f"sps_{m}.psd_peak"].value == P.TABLE6[m]["psd_peak"].value
        assert by[f"sps_{m}.a_rms"].value == pytest.approx(P.implied_aws()["models"][m], abs=6e-4)
        assert by[f"sps_{m}.a_rms"].weight == 0  # implied values are held out
    assert by["nss_3d.a_rms"].value == P.EXPERIMENT["measured_aws"].value
    assert by["sps_3d.psd_peak_below_4hz"].value == P.TABLE8_PSD_BELOW_4HZ["passive"].value
    assert tg.cases["nss_3d"].seat == "nss" and tg.cases["nss_3d"].model == "3d"


def _leaves(tree, prefix=""):
    for k, v in tree.items():
        if isinstance(v, dict):
            yield from _leaves(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def test_calibrated_config_moves_only_estimates_inside_their_ranges():
    cfg = load_config(CALIBRATED)  # the loader rejects unknown keys and out-of-limit values
    base = load_config(ROOT / "config" / "paper.yaml")  # the profile the shipped calibration starts from
    changed = {k for k, p in cfg.params.items() if cfg.get(k) != base.get(k)}
    assert changed
    assert set(dict(_leaves(yaml.safe_load(CALIBRATED.read_text())))) >= changed  # each change is written
    for key in changed:
        p = cfg.params[key]
        assert p.tag == "estimate", f"{key} is tagged {p.tag!r}"
        v = cfg.get(key)
        if p.range is not None:
            assert p.range[0] <= v <= p.range[1], (key, v, p.range)


# --- diagnosis ---------------------------------------------------------------------------------------


def test_modal_table_seat_mode_and_damping_ratio():
    cfg = load_config(overrides={"run.seat": "passive"})
    modes = diagnose.modal_table(cfg, "1d")
    m_s = cfg.seat.mass
    k_s, c_s = diagnose.seat_spring_damper(cfg)
    seat = max(modes, key=lambda x: x["seat_share"])
    # a seat-dominated mode near √(k/m)/2π, damped c/(2√(km)) (the vehicle below it stiffens it a little)
    assert seat["f_hz"] == pytest.approx(math.sqrt(k_s / m_s) / (2 * math.pi), rel=0.1)
    assert seat["zeta"] == pytest.approx(c_s / (2 * math.sqrt(k_s * m_s)), rel=0.15)
    for mode in diagnose.modal_table(cfg, "3d"):
        assert sum(mode["dominant"].values()) <= 1.0 + 1e-9
        assert 0.0 <= mode["seat_share"] <= 1.0


@pytest.mark.parametrize("zeta", [0.05, 0.085, 0.3])
def test_transmissibility_against_scipy_and_identities(zeta):
    m, fn = 85.0, 1.31
    k = m * (2 * math.pi * fn) ** 2
    c = 2 * zeta * math.sqrt(k * m)
    f = np.linspace(0.05, 10.0, 400)
    _, h = signal.freqresp(signal.lti([c, k], [m, c, k]), w=2 * np.pi * f)
    assert diagnose.transmissibility(f, fn, zeta) == pytest.approx(np.abs(h), rel=1e-9)
    assert diagnose.transmissibility(np.array([fn * math.sqrt(2)]), fn, zeta)[0] == pytest.approx(1.0)
    assert diagnose.transmissibility(np.array([fn]), fn, zeta)[0] == pytest.approx(
        math.sqrt(1 + 4 * zeta**2) / (2 * zeta)
    )


def test_linear_seat_prediction_equals_the_analytic_rig_response():
    from compactor_ros.study.runner import SimTask

    f0, amp = 2.0, 0.5  # small: the seat stays far from its end-stops
    cfg = load_config(
        overrides={
            "rig.kind": "sine",
            "rig.freq_hz": f0,
            "rig.amp_ms2": amp,
            "run.seat": "passive",
            "run.duration_s": 20.0,
            "run.warmup_s": 10.0,
            "seat.friction.force": 0.0,
        }
    )
    r = diagnose.run_diag(SimTask.from_config(cfg))
    m_s = cfg.seat.mass
    k_s, c_s = diagnose.seat_spring_damper(cfg)
    exact = amp / math.sqrt(2) * _h(f0, k_s, c_s, m_s)
    assert r["plant"]["end_stop_hits"] == 0
    assert r["floor_a_rms"] == pytest.approx(amp / math.sqrt(2), rel=0.02)
    assert r["a_rms"] == pytest.approx(exact, rel=0.03)  # the simulated seat
    assert r["linear_a_rms"] == pytest.approx(exact, rel=0.03)  # the PSD-based linear prediction
    assert r["floor_psd_peak_hz"] == pytest.approx(f0, abs=0.05)


def test_bag_mode_nss_seat_reports_a_parameter_the_record_does_not_inform(tmp_path, capsys):
    cfg = load_config()
    bag = tmp_path / "short"
    # 12 s: the default warm-up (a third of the record) is not a whole number of exchange periods
    _synthetic_bag(bag, 12500.0, 520.0, float(cfg.get("seat.mass")), float(cfg.get("gravity")), duration=12.0)
    rc = cli_main(["calibrate", "--bag", str(bag), "--seat", "nss", "--params",
                   "seat.friction.force,seat.end_stop.clearance", "--maxiter", "0", "--workers", "1",
                   "--no-report", "--no-progress", "--json"])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    assert res["seat"] == "nss" and res["residual"]["cost"] < res["residual"]["cost_initial"]
    # the seat never reaches its end-stops here: their clearance has no effect and is reported so
    assert res["identifiability"]["identifiable"]["seat.end_stop.clearance"] is False


def _synthetic_nss_bag(path, cfg, m_adj, seed=3, duration=30.0, fs=500.0, noise=0.01):
    """Independent truth: the NSS seat of Table 7 in the geometric form of eqs 15-16 (bar angle x of the
    horizontal springs, not the code's rewritten law), preload P0 = m_adj g, driven by a multi-sine floor
    and integrated by scipy's solve_ivp."""
    m, g = float(cfg.get("seat.mass")), float(cfg.get("gravity"))
    k_s, c_s = float(cfg.get("seat.k_s")), float(cfg.get("seat.c_s"))
    k_n = float(cfg.get("seat.nss.alpha")) * k_s
    a = float(cfg.get("seat.nss.a"))
    b = a / float(cfg.get("seat.nss.beta2"))
    c = float(cfg.get("seat.nss.beta1")) * b
    rng = np.random.default_rng(seed)
    fr = np.linspace(0.5, 6.0, 20)
    amp = 0.05 / (1 + fr / 2.0)  # floor acceleration [m/s²]: small, the seat stays off its end-stops
    ph = rng.uniform(0, 2 * np.pi, fr.size)
    w = 2 * np.pi * fr

    def floor(t):
        s_, co = np.sin(np.multiply.outer(t, w) + ph), np.cos(np.multiply.outer(t, w) + ph)
        return (-(s_ * amp / w**2).sum(-1), -(co * amp / w).sum(-1), (s_ * amp).sum(-1))

    def up_force(u, du):  # springs + preload + damper on the seat, upward [N]
        x = a - math.sqrt(c * c - u * u)  # eq 16
        return m_adj * g - k_s * u + 2.0 * k_n * (b - x) * u / (a - x) - c_s * du  # eq 15

    from scipy.optimize import brentq

    u0 = brentq(lambda u: up_force(u, 0.0) - m * g, -0.99 * c, 0.99 * c)  # static equilibrium
    zf0, vf0, _ = floor(np.asarray(0.0))

    def rhs(t, y):
        zf, vf, _ = floor(np.asarray(t))
        return [y[1], up_force(y[0] - zf, y[1] - vf) / m - g]

    t = np.arange(0.0, duration, 1.0 / fs)
    sol = solve_ivp(rhs, (0, duration), [float(zf0) + u0, float(vf0)], t_eval=t, rtol=1e-10, atol=1e-12,
                    method="DOP853")
    zf, vf, af = floor(t)
    u, du = sol.y[0] - zf, sol.y[1] - vf
    a_seat = np.array([up_force(ui, dui) / m - g for ui, dui in zip(u, du, strict=True)])
    assert np.max(np.abs(u - u0)) < float(cfg.get("seat.end_stop.clearance"))
    noisy = [x + noise * rng.standard_normal(t.size) for x in (af, a_seat)]
    _write_imu_bag(path, t, *noisy, g)


def test_bag_mode_fits_the_nss_weight_setting_from_an_independent_nss_bag(tmp_path, capsys):
    """A preload set for 93 kg under an 85 kg driver: the fit recovers the 8 kg offset (the odd spring
    law makes +8 and -8 kg indistinguishable, so either side is right)."""
    cfg = load_config(overrides={"seat.friction.force": 0.0})
    bag = tmp_path / "nss"
    _synthetic_nss_bag(bag, cfg, m_adj=93.0)
    rc = cli_main(["calibrate", "--bag", str(bag), "--seat", "nss", "--params", "seat.nss.m_adj",
                   "--set", "seat.nss.preload=fixed", "--set", "seat.friction.force=0", "--maxiter", "3",
                   "--workers", "2", "--no-report", "--no-progress", "--json"])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    offset = abs(res["params"]["seat.nss.m_adj"] - float(cfg.get("seat.mass")))
    assert offset == pytest.approx(8.0, abs=0.3)
    assert res["r2"]["fitted"] > 0.9


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_analyze_and_bag_mode_on_a_bag_written_by_rosbags(tmp_path, capsys, storage):
    """A seat + cab-floor Imu bag from another library (rosbags' Writer): analyze reads it (the floor gives
    the SEAT value) and calibrate --bag recovers the 1-DOF seat behind it."""
    cfg = load_config()
    m, g = float(cfg.get("seat.mass")), float(cfg.get("gravity"))
    bag = tmp_path / "foreign"
    _synthetic_bag(bag, 11000.0, 450.0, m, g, duration=16.0, storage=storage)
    assert cli_main(["analyze", str(bag), "--json"]) == 0
    (r,) = json.loads(capsys.readouterr().out)
    assert r["samples"] == 8000 and r["fs_hz"] == pytest.approx(500.0)
    assert r["seat_value"] is not None and r["seat_value"] > 0
    rc = cli_main(["calibrate", "--bag", str(bag), "--params", "seat.passive.k_s,seat.passive.c_s",
                   "--set", "seat.friction.force=0", "--maxiter", "2", "--popsize", "4", "--workers", "2",
                   "--no-report", "--no-progress", "--json"])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    assert res["params"]["seat.passive.k_s"] == pytest.approx(11000.0, rel=0.03)
    assert res["params"]["seat.passive.c_s"] == pytest.approx(450.0, rel=0.05)


@pytest.mark.parametrize("opt,rel", [("--out", "a_file/fit.yaml"), ("--report", "a_file"), ("--out", ".")])
def test_an_unwritable_output_is_refused_before_the_fit(tmp_path, capsys, monkeypatch, opt, rel):
    from compactor_ros.study.calibration import calibrate as cal

    def no_fit(*a, **k):
        raise AssertionError("the fit ran")

    monkeypatch.setattr(cal, "calibrate_targets", no_fit)
    (tmp_path / "a_file").write_text("")
    rc, err = _err(capsys, ["calibrate", "--targets", str(PAPER_TARGETS), "--params", "seat.friction.force",
                            opt, str(tmp_path / rel)])
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert err.startswith(f"compactor calibrate: error: {opt} "), err


def test_out_creates_its_directory(tmp_path, capsys):
    cfg = load_config()
    tp = _rig_targets(tmp_path, 13000.0, 700.0, float(cfg.get("seat.mass")), freqs=(1.5, 3.0))
    out = tmp_path / "new" / "dir" / "fit.yaml"
    rc = cli_main(["calibrate", "--targets", str(tp), "--params", "seat.passive.k_s", "--maxiter", "0",
                   "--workers", "1", "--no-progress", "--no-report", "--out", str(out)])
    assert rc == 0 and load_config(out).get("seat.passive.k_s") != cfg.get("seat.passive.k_s")


def test_a_too_short_bag_names_the_bag_not_a_run_setting(tmp_path, capsys):
    cfg = load_config()
    bag = tmp_path / "short2s"
    _synthetic_bag(bag, 12500.0, 520.0, float(cfg.get("seat.mass")), float(cfg.get("gravity")), duration=2.0)
    rc, err = _err(capsys, ["calibrate", "--bag", str(bag), "--params", "seat.passive.c_s", "--no-report"])
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert f"--bag {bag}:" in err and "too short" in err and "run.duration_s" not in err


# --- a CSV instead of a bag: the same samples, the same fit -------------------------------------------------


def test_csv_gives_the_bag_fit_for_the_same_samples(tmp_path, capsys):
    cfg = load_config()
    m, g = float(cfg.get("seat.mass")), float(cfg.get("gravity"))
    bag, sheet, bare = tmp_path / "bag", tmp_path / "rig.csv", tmp_path / "rig_nog.txt"
    for path, storage in ((bag, None), (sheet, "csv"), (bare, "csv-nog")):
        _synthetic_bag(path, 11500.0, 480.0, m, g, duration=10.0, storage=storage)
    common = ["--params", "seat.passive.k_s,seat.passive.c_s", "--set", "seat.friction.force=0",
              "--maxiter", "1", "--popsize", "3", "--workers", "1", "--no-report", "--no-progress", "--json"]
    fits = {}
    for name, src in (("bag", ["--bag", str(bag)]), ("csv", ["--csv", str(sheet)]),
                      ("bag-option", ["--bag", str(sheet)]),   # a CSV given where a bag is: by its content
                      ("nog", ["--csv", str(bare)])):
        assert cli_main(["calibrate", *src, *common]) == 0
        out, err = capsys.readouterr()
        fits[name] = json.loads(out)
        if name != "bag":
            assert "gravity" in err and "detected" in err   # said what it detected
    ref = fits["bag"]
    for name in ("csv", "bag-option", "nog"):
        for k, v in ref["params"].items():
            assert fits[name]["params"][k] == pytest.approx(v, rel=1e-9), (name, k)
        assert fits[name]["r2"]["fitted"] == pytest.approx(ref["r2"]["fitted"], rel=1e-9)
        cols = (fits[name]["csv"]["floor_column"], fits[name]["csv"]["seat_column"])
        assert cols == ("floor_acc", "seat_acc")
    assert fits["nog"]["csv"]["gravity_in_file"] == "removed"
    assert fits["csv"]["csv"]["gravity_in_file"] == "included"


@pytest.mark.parametrize(("text", "argv", "needle"), [
    ("t,seat\n0,9.8\n0.01,9.8\n", [], "no floor column: give --floor-column NAME (columns: t, seat)"),
    ("t,seat,floor\n0,9.8,9.8\n0.01,9.8,9.8\n", ["--floor-column", "base"], "--floor-column 'base': no such"),
    (None, [], "not a CSV file (a bag? use --bag)"),
    (None, ["--seat-column", "x"], "--seat-column: applies to a CSV file"),
])
def test_csv_errors_are_one_line(tmp_path, capsys, text, argv, needle):
    if text is None:
        path = tmp_path / "bag"
        cfg = load_config()
        _synthetic_bag(path, 11500.0, 480.0, float(cfg.get("seat.mass")), 9.81, duration=3.0)
        opt = "--csv" if not argv else "--bag"
    else:
        path, opt = tmp_path / "x.csv", "--csv"
        path.write_text(text)
    argv = ["calibrate", opt, str(path), "--params", "seat.passive.k_s", "--no-report", *argv]
    rc, err = _err(capsys, argv)
    assert rc == 2 and needle in err and len(err.splitlines()) == 1, err


def test_targets_mode_transmissibility_is_the_h1_estimate() -> None:
    """The targets mode's simulated transmissibility (diagnose.run_diag) is the H1 estimate of the bag mode
    and of `compactor sim`: on a rig sweep of a linear passive seat, the analytic 1-DOF |T| within 2 %."""
    from compactor_ros.study.runner import SimTask

    k, c, m = 15_000.0, 700.0, 85.0
    cfg = load_config(overrides={
        "rig.kind": "sweep", "rig.sweep_f0_hz": 0.3, "rig.sweep_f1_hz": 20.0, "rig.amp_ms2": 1.0,
        "run.seat": "passive", "seat.passive.k_s": k, "seat.passive.c_s": c, "seat.mass": m,
        "seat.friction.force": 0.0, "run.warmup_s": 5.0, "run.duration_s": 60.0,
    })
    h1 = diagnose.run_diag(SimTask.from_config(cfg))["h1"]
    f = np.asarray(h1["freq_hz"])
    band = (f >= 0.5) & (f <= 10.0)
    w = 2 * np.pi * f[band]
    exact = np.abs((k + 1j * w * c) / (k - m * w**2 + 1j * w * c))  # base-excitation 1-DOF, independent
    np.testing.assert_allclose(np.asarray(h1["magnitude"])[band], exact, rtol=0.02)
    assert min(h1["coherence"][i] for i in np.flatnonzero(band)) > 0.98
    assert h1["method"]["estimator"].startswith("H1")


def test_report_warns_when_the_transmissibility_has_too_few_averages() -> None:
    from compactor_ros.study.calibration.calreport import transmissibility_lines

    tr = {"method": {"estimator": "H1", "window": "hann", "segment_s": 10.0, "overlap": 0.75, "df_hz": 0.1,
                     "averages": 1}}
    assert any("coherence is 1 by construction" in ln for ln in transmissibility_lines(tr))
    tr["method"]["averages"] = 21
    assert not any("coherence is 1 by construction" in ln for ln in transmissibility_lines(tr))
    assert transmissibility_lines({}) == []


def test_a_fit_to_swapped_channels_is_not_valid_and_its_out_not_written(tmp_path, capsys):
    """Independent truth: the 1-DOF seat of scipy's solve_ivp (as above). Its record fits (R² > 0.95, no
    fit finding); the same record with the seat and floor channels swapped cannot be a seat's response to
    its floor: the fit is FIT_POOR (invalid: R² < 0), a parameter lands on its range bound (FIT_AT_BOUND),
    and the --out asked for is refused (exit 2) rather than made a loadable configuration."""
    from compactor_ros.study.calibration.calibrate import FIT_R2_INVALID

    cfg = load_config()
    m, g = float(cfg.get("seat.mass")), float(cfg.get("gravity"))
    sheet = tmp_path / "rig.csv"
    _synthetic_bag(sheet, 12500.0, 520.0, m, g, storage="csv", duration=16.0)
    swapped = tmp_path / "swapped.csv"
    lines = sheet.read_text().splitlines()
    swapped.write_text("t [s],seat_acc,floor_acc\n" + "\n".join(lines[1:]) + "\n")  # same columns, renamed
    common = ["--params", "seat.passive.k_s,seat.passive.c_s", "--set", "seat.friction.force=0",
              "--maxiter", "2", "--popsize", "4", "--workers", "1", "--no-report", "--no-progress", "--json"]
    assert cli_main(["calibrate", "--csv", str(sheet), *common]) == 0
    ok = json.loads(capsys.readouterr().out)
    assert ok["r2"]["fitted"] > 0.95 and not [w for w in ok["warnings"] if w["code"].startswith("FIT_")]
    out = tmp_path / "fit.yaml"
    rc = cli_main(["calibrate", "--csv", str(swapped), *common, "--out", str(out)])
    captured = capsys.readouterr()
    res = json.loads(captured.out)
    assert rc == 2 and not out.exists() and f"--out {out}: not written: the fit is not valid (FIT_POOR)" \
        in captured.err
    assert res["r2"]["fitted"] < FIT_R2_INVALID and res["valid"] is False
    poor = [w for w in res["warnings"] if w["code"] == "FIT_POOR"]
    assert poor and poor[0]["severity"] == "invalid" and "swapped" in poor[0]["message"]
    at = [w for w in res["warnings"] if w["code"] == "FIT_AT_BOUND"]
    for w in at:  # each names a fitted value that is a bound of its range
        lo, hi = res["bounds"][w["source"]]
        assert res["params"][w["source"]] == pytest.approx(lo if w["bound"] == "lower" else hi, rel=0.02)
    assert at
