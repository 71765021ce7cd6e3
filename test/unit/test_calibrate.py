"""config/calibrated.yaml admissibility and compactor_ros.study.calibrate against independent truth.

* The calibrated config is checked against the schema's own tags and ranges (``cfg.params``), not against
  the calibration code: only ``estimate`` values inside their ranges, plus model.md §7's seat fallback.
* Modal analysis: the 1-D eigenfrequencies of model.md §11 and the seat's damping ratio c/(2√(km)).
* Transmissibility: textbook identities and scipy's frequency response of (cs + k)/(ms² + cs + k).
* The linear-seat prediction of :func:`run_diag` equals the analytic response of the seat rig to a sine.
* The search logic of :func:`calibrate` (order, stop rule, ranges) on a synthetic peak-frequency law.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy import signal

from compactor_ros.config import load_config
from compactor_ros.errors import ConfigError
from compactor_ros.study import calibrate as cal

ROOT = Path(__file__).resolve().parents[2]
CALIBRATED = ROOT / "config" / "calibrated.yaml"
# model.md §7: "Calibration fallback ... k_s ≈ 15 kN/m and c_s = 600–800 N s/m"
FALLBACK_KS = 15000.0
FALLBACK_CS = (600.0, 800.0)


def _leaves(tree, prefix=""):
    for k, v in tree.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            yield from _leaves(v, key + ".")
        else:
            yield key, v


def test_calibrated_config_moves_only_estimates_inside_their_ranges():
    cfg = load_config(CALIBRATED)  # the loader itself rejects unknown keys and out-of-limit values
    default = load_config()
    raw = dict(_leaves(yaml.safe_load(CALIBRATED.read_text())))
    assert raw, "calibrated.yaml sets nothing"
    changed = {k for k, p in cfg.params.items() if cfg.get(k) != default.get(k)}
    assert changed == set(raw)  # every entry is a real change, every change is in the file
    for key in changed:
        p = cfg.params[key]
        v = cfg.get(key)
        if key in ("seat.k_s", "seat.c_s"):  # model.md §7 fallback (k_s tagged paper, §10 third knob)
            if key == "seat.k_s":
                assert p.range[0] <= v <= p.range[1] and v <= FALLBACK_KS * 1.05, (key, v)
            else:
                assert FALLBACK_CS[0] <= v <= FALLBACK_CS[1], (key, v)
            continue
        assert p.tag == "estimate", f"{key} is tagged {p.tag!r}: not a calibration knob"
        assert p.range is not None and p.range[0] <= v <= p.range[1], (key, v, p.range)
    # model.md §10: the knobs are I_cy, then n, then k_s (plus the §7 seat damping): nothing else moves
    assert changed <= {"vehicle.inertia.cab_pitch", "soil.wheel.n", "seat.k_s", "seat.c_s"}
    # no run setting or paper result sneaks in
    assert not any(cfg.params[k].tag == "run" for k in changed)


def test_calibrated_config_documents_every_entry():
    lines = [ln for ln in CALIBRATED.read_text().splitlines()
             if ln.strip() and not ln.lstrip().startswith("#")]
    leaves = [ln for ln in lines if not ln.rstrip().endswith(":")]
    assert leaves
    for ln in leaves:
        # a reason and the number moved from/to, on the entry's own line
        assert re.search(r"#.*from\s+[-0-9.e+]+\s+to\s+[-0-9.e+]+", ln), ln


def test_calibrated_config_is_accepted_by_every_command():
    from compactor_ros.cli.main import main as cli_main

    # `compactor sim` takes --config like every command; a 2 s run proves the file is usable end to end
    assert cli_main(["sim", "--config", str(CALIBRATED), "--set", "run.duration_s=2",
                     "--set", "run.warmup_s=0.5", "--json"]) == 0


def test_modal_table_matches_the_spec_eigenfrequencies_and_seat_damping():
    cfg = load_config(overrides={"run.seat": "passive"})
    modes = cal.modal_table(cfg, "1d")
    # model.md §11: 1-D, Σk_d = 7.8 MN/m: 1.31 (seat), 2.60 (vehicle), 7.82 (cab), 9.74 (drum)
    f = [m["f_hz"] for m in modes]
    assert f == pytest.approx([1.31, 2.60, 7.82, 9.74], abs=0.006)
    m_s, k_s, c_s = cfg.seat.mass, cfg.seat.k_s, cfg.seat.c_s
    assert modes[0]["zeta"] == pytest.approx(c_s / (2 * math.sqrt(k_s * m_s)), rel=0.02)  # 0.085 (§7)
    assert modes[0]["seat_share"] > 0.99
    for m in cal.modal_table(cfg, "3d"):
        assert sum(m["dominant"].values()) <= 1.0 + 1e-9
        assert 0.0 <= m["seat_share"] <= 1.0


@pytest.mark.parametrize("zeta", [0.05, 0.085, 0.3])
def test_transmissibility_against_scipy_and_identities(zeta):
    m, fn = 85.0, 1.31
    k = m * (2 * math.pi * fn) ** 2
    c = 2 * zeta * math.sqrt(k * m)
    f = np.linspace(0.05, 10.0, 400)
    _, h = signal.freqresp(signal.lti([c, k], [m, c, k]), w=2 * np.pi * f)
    assert cal.transmissibility(f, fn, zeta) == pytest.approx(np.abs(h), rel=1e-9)
    assert cal.transmissibility(np.array([fn * math.sqrt(2)]), fn, zeta)[0] == pytest.approx(1.0)
    assert cal.transmissibility(np.array([fn]), fn, zeta)[0] == pytest.approx(
        math.sqrt(1 + 4 * zeta**2) / (2 * zeta))


def test_linear_seat_prediction_equals_the_analytic_rig_response():
    from compactor_ros.study.runner import SimTask

    f0, amp = 2.0, 0.5  # small: the seat stays far from its end-stops
    cfg = load_config(overrides={"rig.kind": "sine", "rig.freq_hz": f0, "rig.amp_ms2": amp,
                                 "run.seat": "passive", "run.duration_s": 20.0, "run.warmup_s": 10.0})
    r = cal.run_diag(SimTask.from_config(cfg))
    m_s, k_s, c_s = cfg.seat.mass, cfg.seat.k_s, cfg.seat.c_s
    fn, z = math.sqrt(k_s / m_s) / (2 * math.pi), c_s / (2 * math.sqrt(k_s * m_s))
    exact = amp / math.sqrt(2) * float(cal.transmissibility(np.array([f0]), fn, z)[0])
    assert r["plant"]["end_stop_hits"] == 0
    assert r["floor_a_rms"] == pytest.approx(amp / math.sqrt(2), rel=0.02)
    assert r["a_rms"] == pytest.approx(exact, rel=0.03)  # the simulated seat
    assert r["linear_a_rms"] == pytest.approx(exact, rel=0.03)  # the PSD-based linear prediction
    assert r["floor_psd_peak_hz"] == pytest.approx(f0, abs=0.05)


def _fake_run(law):
    """A stand-in for the simulations: the seat PSD is a narrow peak at law(config) Hz."""
    f = np.arange(0, 10.01, 0.1)

    def run(configs, workers):
        out = []
        for c in configs:
            fp = law(c)
            out.append({"f": f.tolist(), "G_seat": np.exp(-((f - fp) / 0.05) ** 2).tolist(), "a_rms": 1.0})
        return out
    return run


def test_calibrate_follows_the_spec_order_and_stops_at_the_target(monkeypatch):
    calls = []

    def law(c):  # peak 1.5 Hz; I_cy does nothing, n moves it 1 Hz per unit below 0.7
        calls.append((c.get("vehicle.inertia.cab_pitch"), c.get("soil.wheel.n"), c.get("seat.k_s")))
        return round(1.5 + (0.7 - c.get("soil.wheel.n")) * 2.0, 1)

    monkeypatch.setattr(cal, "_run", _fake_run(law))
    res = cal.calibrate(load_config(), seeds=1, target_hz=1.9)
    assert res["reached"] is True
    assert res["values"] == {"vehicle.inertia.cab_pitch": {"from": 500.0, "to": 500.0},  # tie: no move
                             "soil.wheel.n": {"from": 0.7, "to": 0.5}}
    assert [s["name"] for s in res["stages"]] == ["vehicle.inertia.cab_pitch", "soil.wheel.n"]  # k_s untried
    assert all(ks == 5800.0 for _, _, ks in calls)
    text = cal.calibrated_yaml(res)
    assert load_config(overrides=dict(_leaves(yaml.safe_load(text)))).get("soil.wheel.n") == 0.5
    assert "cab_pitch" not in text  # an unmoved knob writes nothing


def test_calibrate_falls_back_to_the_seat_only_if_it_helps(monkeypatch):
    def law(c):  # only the §7 seat fallback reaches the target
        return 1.9 if c.get("seat.c_s") >= 700.0 else 1.5

    monkeypatch.setattr(cal, "_run", _fake_run(law))
    res = cal.calibrate(load_config(), seeds=1, target_hz=1.9)
    assert res["reached"] and res["values"]["seat.c_s"]["to"] == 700.0  # smallest move that reaches it
    assert res["values"]["seat.k_s"]["to"] == 15000.0
    monkeypatch.setattr(cal, "_run", _fake_run(lambda c: 1.5))
    res = cal.calibrate(load_config(), seeds=1, target_hz=1.9)
    assert not res["reached"]
    assert all(v["to"] == v["from"] for v in res["values"].values())  # nothing improved: nothing moves


def test_calibrate_grids_stay_inside_the_config_ranges():
    cfg = load_config()
    for key, grid in cal.ORDER:
        lo, hi = cfg.params[key].range
        assert lo <= min(grid) and max(grid) <= hi
    lo, hi = cfg.params["seat.c_s"].range
    assert all(lo <= c <= hi and FALLBACK_CS[0] <= c <= FALLBACK_CS[1] for _, c in cal.FALLBACK)
    with pytest.raises(ConfigError):
        load_config(overrides={"soil.wheel.n": 1.2})  # the loader refuses an out-of-range estimate
