"""The reproduction: paper data and its percent convention, and the report generator on a small grid.

The report's "ours" numbers must come from runs: they are checked against independent single simulations
and a plain r.m.s. computed here, never against fixtures.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from compactor_ros.cli.main import main as cli_main
from compactor_ros.config import load_config
from compactor_ros.study.reproduction import paper
from compactor_ros.study.reproduction.cases import Plan, build_cases
from compactor_ros.study.reproduction.reproduce import reproduce

ROOT = Path(__file__).resolve().parents[2]
CALIBRATED = ROOT / "config" / "calibrated.yaml"

# --- the paper's numbers --------------------------------------------------------------------------


def test_percent_convention_reproduces_the_papers_own_percentages():
    # (larger − smaller)/larger reproduces every percentage the paper prints
    t6 = {m: v["psd_peak"].value for m, v in paper.TABLE6.items()}
    for (a, b), rep in paper.SEC42_PSD_PCT.items():
        assert paper.pct(t6[a], t6[b]) == pytest.approx(rep.value, abs=0.05)
    t8 = {s: v.value for s, v in paper.TABLE8_PSD_BELOW_4HZ.items()}
    for s, rep in paper.SEC44_PSD_RED_PCT.items():
        assert paper.pct(t8["passive"], t8[s]) == pytest.approx(rep.value, abs=0.05)
    e = paper.EXPERIMENT
    assert paper.pct(e["measured_aws"].value, e["simulated_aws"].value) == pytest.approx(
        e["difference_pct"].value, abs=0.05)
    # the other convention, (larger − smaller)/smaller, would not give the printed 9.6 %
    assert 100 * (0.2385 - 0.2157) / 0.2157 == pytest.approx(10.6, abs=0.05)


def test_implied_aws_match_the_spec_derivation():
    imp = paper.implied_aws()  # [derived] from the paper's percentages
    for m, v in {"1d": 1.148, "2d": 0.814, "3d": 0.736}.items():
        assert imp["models"][m] == pytest.approx(v, abs=0.0015)
    for s, v in {"passive": 0.736, "sac": 0.559, "nss": 0.216, "sac+nss": 0.146}.items():
        assert imp["seats"][s] == pytest.approx(v, abs=0.0015)
    # and the consistency check: these give 29.1 % for 1-D over 2-D
    assert paper.pct(imp["models"]["1d"], imp["models"]["2d"]) == pytest.approx(29.1, abs=0.1)


def test_no_numeric_module_imports_the_paper_results():
    for sub in ("model", "control", "comfort", "sim", "sensing"):
        for f in (ROOT / "compactor_ros" / sub).glob("*.py"):
            text = f.read_text()
            assert "reproduction.paper" not in text and "reproduction import paper" not in text, f


# --- the generator on a small grid ----------------------------------------------------------------

SMALL = Plan(duration_s=4.0, warmup_s=1.0, seeds=2, models=("1d", "2d"), seat_model="1d",
             masses=(70.0, 100.0), speeds=(2.0, 5.0), sensitivity=("excitation.me_e",))


#: Per figure file name: what its axes hold when it is saved (artists, not pixels).
FIGS: dict[str, dict] = {}


def _record(fig, path):
    fig.tight_layout()  # as plots.save does: the extents as the figure is written
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    axes = []
    for ax in fig.axes:
        lines = [{"label": ln.get_label(), "gid": ln.get_gid(), "x": list(map(float, ln.get_xdata())),
                  "y": np.asarray(ln.get_ydata(), dtype=float)} for ln in ax.get_lines()]
        bars = [{"gid": b.get_gid(), "width": b.get_width(), "color": b.get_facecolor()}
                for b in ax.patches if getattr(b, "get_gid", lambda: None)()]
        leg = ax.get_legend()
        axes.append({"xscale": ax.get_xscale(), "xlim": ax.get_xlim(), "ylim": ax.get_ylim(), "lines": lines,
                     "bars": bars, "texts": [t.get_text() for t in ax.texts],
                     "ylabels": [t.get_text() for t in ax.get_yticklabels()],
                     # beside or above the data, never over it
                     "legend_outside": leg is not None and not leg.get_window_extent(r).overlaps(
                         ax.get_window_extent(r)),
                     "legend_title": leg.get_title().get_text() if leg else None,
                     "containers": [[s_[1][1] - s_[0][1] for s_ in c.lines[2][0].get_segments()]
                                    for c in ax.containers if hasattr(c, "has_yerr") and c.has_yerr]})
    FIGS[Path(path).stem] = {"axes": axes}


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    from compactor_ros import plots

    out = tmp_path_factory.mktemp("repro")
    real = plots.save

    def spy(fig, path):
        _record(fig, path)
        return real(fig, path)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plots, "save", spy)
        comp = reproduce(load_config(), SMALL, out=out, workers=2)
    return comp, out


def test_reports_drawn_in_parallel_are_the_one_process_reports(tmp_path):
    """write_reports spreads the figures of several reports over worker processes, one figure part per task:
    the same files, byte for byte, as one process drawing report after report."""
    from compactor_ros.study.reproduction.reproduce import reproduce_sets

    paper_cfg = load_config(ROOT / "config" / "paper.yaml")
    dirs = {}
    for w in (1, 2):
        base = tmp_path / f"w{w}"
        comp, done = reproduce_sets(load_config(), [("paper", paper_cfg, base / "paper")], SMALL, out=base,
                                    workers=w)
        assert set(comp["paths"]) == set(done[0][1]["paths"])
        assert {"fig8c", "sensitivity"} <= set(comp["paths"])
        dirs[w] = base
    names = sorted(p.relative_to(dirs[1]) for p in dirs[1].rglob("*.png"))
    assert names == sorted(p.relative_to(dirs[2]) for p in dirs[2].rglob("*.png")) and len(names) >= 8
    for n in names:
        assert (dirs[1] / n).read_bytes() == (dirs[2] / n).read_bytes(), n


def _single(overrides):
    """An independent run: config from scratch, simulate, plain r.m.s. and the evaluation."""
    from compactor_ros.comfort import evaluate
    from compactor_ros.sim import simulate

    cfg = load_config(overrides={"run.duration_s": 4.0, "run.warmup_s": 1.0, **overrides})
    res = simulate(cfg)
    ev = evaluate(res.seat_acc, 1.0 / cfg.run.dt_exchange, floor=res.floor_acc, cfg=cfg).to_dict()
    return float(np.sqrt(np.mean(np.asarray(res.seat_acc) ** 2))), ev


def test_case_list_covers_every_item():
    cases = build_cases(load_config(), SMALL)
    groups = {c.group for c in cases}
    assert groups == {"models", "seats", "fig12a", "fig12b", "sensitivity"}
    seats = {(c.meta["seat"], c.meta["actuator"]) for c in cases if c.group == "seats"}
    assert seats == {("passive", "ideal"), ("sac", "ideal"), ("nss", "ideal"), ("sac+nss", "ideal"),
                     ("sac", "semi-active"), ("sac+nss", "semi-active")}
    assert sum(c.group == "fig12a" for c in cases) == 4 * 2 * 2  # seats × masses × seeds
    assert {c.meta["seed"] for c in cases if c.group == "fig12b"} == {0, 1}
    sens = [c for c in cases if c.group == "sensitivity"]
    assert {(c.meta["seat"], c.meta["value"]) for c in sens} == {
        (s, v) for s in ("passive", "sac+nss") for v in (3.5, 4.5)}  # the range ends of me_e
    # the full default plan varies every estimate that has a range or choices
    full = build_cases(load_config(), Plan(masses=(85.0,), speeds=(4.0,), seeds=1))
    keys = {c.meta["key"] for c in full if c.group == "sensitivity"}
    assert {"vehicle.inertia.cab_pitch", "soil.wheel.contact", "seat.end_stop.k", "terrain.tracks"} <= keys
    # with the default rigid wheel-ground contact the Bekker soil and the tread node do not exist
    assert load_config().get("soil.wheel.contact") == "rigid"
    assert not {"soil.wheel.n", "vehicle.tyre.width", "vehicle.tyre.tread_mass"} & keys
    series = build_cases(load_config(overrides={"soil.wheel.contact": "series"}),
                         Plan(masses=(85.0,), speeds=(4.0,), seeds=1))
    assert {"soil.wheel.n", "vehicle.tyre.width", "vehicle.tyre.tread_mass"} <= {
        c.meta["key"] for c in series if c.group == "sensitivity"}
    # the passive seat's own spring is varied for SPS only, not for SAC+NSS (Table 7's k_s)
    assert {c.meta["seat"] for c in full if c.group == "sensitivity" and c.meta["key"] == "seat.passive.k_s"
            } == {"passive"}
    assert "seat.k_s" not in keys  # a 'paper' value, not an estimate
    assert "controller.skyhook_c" not in keys  # inactive under the fuzzy-pid law


def test_models_table_numbers_come_from_runs(small):
    comp, _ = small
    for model in ("1d", "2d"):
        runs = [_single({"run.model": model, "run.seat": "passive", "run.seed": s}) for s in (0, 1)]
        rms = [r[0] for r in runs]
        ours = comp["table6"]["models"][model]["ours"]
        assert ours["a_rms"]["mean"] == pytest.approx(np.mean(rms), rel=1e-12)
        assert ours["a_rms"]["std"] == pytest.approx(np.std(rms, ddof=1), rel=1e-12)
        assert ours["a_rms"]["sd"] == ours["a_rms"]["std"]
        from scipy import stats as sps

        lo, hi = sps.t.interval(0.95, 1, loc=np.mean(rms), scale=sps.sem(rms))
        assert (ours["a_rms"]["ci95_low"], ours["a_rms"]["ci95_high"]) == (pytest.approx(lo, rel=1e-10),
                                                                          pytest.approx(hi, rel=1e-10))
        # the peak frequency: per seed and median/range, no mean
        f = [r[1]["psd_peak_hz"] for r in runs]
        pk = ours["psd_peak_hz"]
        assert "mean" not in pk and pk["values"] == f and pk["seeds"] == [0, 1]
        assert pk["median"] == pytest.approx(np.median(f)) and (pk["min"], pk["max"]) == (min(f), max(f))
        assert ours["a_w"]["mean"] == pytest.approx(np.mean([r[1]["a_w"] for r in runs]), rel=1e-12)
        assert ours["psd_peak"]["mean"] == pytest.approx(np.mean([r[1]["psd_peak"] for r in runs]), rel=1e-12)
        cmpd = comp["table6"]["models"][model]["compare"]["psd_peak_hz"]
        assert cmpd["paper"] == paper.TABLE6[model]["psd_peak_hz"].value
        assert cmpd["ours"] == pk["median"]
        assert cmpd["diff"] == pytest.approx(cmpd["ours"] - cmpd["paper"])
    # 2-D vs 1-D: the reduction (1-D − 2-D)/1-D per seed (1-D the baseline), then averaged
    r1 = [_single({"run.model": "1d", "run.seat": "passive", "run.seed": s})[0] for s in (0, 1)]
    r2 = [_single({"run.model": "2d", "run.seat": "passive", "run.seed": s})[0] for s in (0, 1)]
    pair = comp["table6"]["pairs"]["1d>2d"]
    excess = [100 * (a - b) / a for a, b in zip(r1, r2, strict=True)]
    assert pair["aws_pct"]["mean"] == pytest.approx(np.mean(excess))
    assert pair["paper_aws_pct"] == 29.1
    assert pair["baseline"] == "1d" and pair["new"] == "2d"


def test_seat_table_reductions_and_orderings(small):
    comp, _ = small
    t8 = comp["table8"]
    a = {s: np.mean([_single({"run.model": "1d", "run.seat": s, "run.seed": sd})[0] for sd in (0, 1)])
         for s in ("passive", "nss")}
    assert t8["nss/ideal"]["ours"]["a_rms"]["mean"] == pytest.approx(a["nss"], rel=1e-12)
    red = t8["nss/ideal"]["reduction_vs_sps"]
    assert red["paper_aws_pct"] == 70.7
    assert red["aws_pct"]["n"] == 2
    # the mean of the per-seed reductions lies between their extremes
    assert red["aws_pct"]["min"] <= red["aws_pct"]["mean"] <= red["aws_pct"]["max"]
    # the semi-active variant is reported beside the ideal one, with controller statistics
    assert "sac+nss/semi-active" in t8 and t8["sac+nss/semi-active"]["controller"]
    o = comp["orderings"]["seats_aws"]
    v = o["values"]
    assert o["holds"] == (v["passive"] > v["sac"] > v["nss"] > v["sac+nss"])
    assert o["source"].startswith("Fig 11b")
    e = comp["experiment"]
    assert e["ours_a_rms"]["mean"] == pytest.approx(a["nss"], rel=1e-12)
    # (measured − ours)/measured: the measurement is the baseline, as for the paper's 9.6 %
    assert e["ours_vs_measured_pct"] == pytest.approx(100 * (0.2385 - a["nss"]) / 0.2385)
    assert e["ours_vs_paper_sim_pct"] == pytest.approx(100 * (0.2157 - a["nss"]) / 0.2157)
    # every row says which controller variant it is; only the ideal Fuzzy-PID rows are the paper's
    assert t8["sac+nss/ideal"]["papers_controller"] is True
    assert t8["sac+nss/semi-active"]["papers_controller"] is False
    assert "not the paper's controller" in t8["sac+nss/semi-active"]["variant"]
    assert "the paper's controller" in t8["sac+nss/ideal"]["variant"]
    assert t8["nss/ideal"]["variant"] == "NSS"
    assert red["baseline"] == "passive/ideal"


def test_fig12_curves_and_trend_flags(small):
    comp, _ = small
    cv = comp["fig12"]["fig12a"]["curves"]["passive"]
    assert cv["x"] == [70.0, 100.0]
    lo = [_single({"run.model": "1d", "run.seat": "passive", "seat.mass": 70.0, "run.seed": s})[0]
          for s in (0, 1)]
    hi = [_single({"run.model": "1d", "run.seat": "passive", "seat.mass": 100.0, "run.seed": s})[0]
          for s in (0, 1)]
    assert cv["a_rms"] == pytest.approx([np.mean(lo), np.mean(hi)], rel=1e-12)  # the mean over seeds
    assert cv["n"] == [2, 2] and cv["seeds"] == [[0, 1], [0, 1]]
    from scipy import stats as sps

    assert cv["a_rms_ci95_half"] == pytest.approx([sps.t.ppf(0.975, 1) * sps.sem(v) for v in (lo, hi)],
                                                  rel=1e-10)
    lo, hi = np.mean(lo), np.mean(hi)
    assert comp["orderings"]["mass_falls"]["per_seat"]["passive"]["holds"] == (hi < lo)
    b = comp["fig12"]["fig12b"]["curves"]
    assert set(b) == {"passive", "sac", "nss", "sac+nss"}
    holds = all(b[s]["a_rms"][1] > b[s]["a_rms"][0] for s in b)
    assert comp["orderings"]["speed_rises"]["holds"] == holds


def test_sensitivity_rows(small):
    comp, _ = small
    sens = comp["sensitivity"]
    (row,) = sens["parameters"]
    assert row["key"] == "excitation.me_e" and row["base"] == 3.9
    ref = sens["reference"]["passive"]["a_rms"]
    for run in row["runs"]:
        one = _single({"run.model": "1d", "run.seat": run["seat"], "excitation.me_e": run["value"]})[0]
        assert run["a_rms"] == pytest.approx(one, rel=1e-12)
        if run["seat"] == "passive":
            assert run["a_rms_change_pct"] == pytest.approx(100 * (one / ref - 1))
    assert any(x["key"] == "controller.skyhook_c" for x in sens["not_varied"])


def test_report_files(small):
    comp, out = small
    md = (out / "REPORT.md").read_text()
    for needle in ("Table 6", "Table 8", "Fig 8c", "Fig 11b", "Fig 12", "0.2385", "0.2157", "2.299",
                   "0.621", "80.1", "eq 23", "Wk", "(larger - smaller) / larger", "semi-active",
                   "No calibration", "Terrain-seed spread", "`excitation.me_e`"):
        assert needle in md, needle
    ours = comp["table6"]["models"]["1d"]["ours"]["a_rms"]
    assert f"{ours['mean']:.3f} ± {ours['ci95_half']:.3f}" in md  # mean ± 95 % CI half-width
    for needle in ("mean ± 95 % CI of the mean (Student t, 1 dof, n = 2 seeds)", "median [min–max]",
                   "(baseline - new) / baseline", "(SPS − seat)/SPS", "2-D vs 1-D",
                   "SAC+NSS (printed Fuzzy-PID, ideal actuator: the paper's controller)",
                   "SAC+NSS (printed Fuzzy-PID law, semi-active damper: not the paper's controller)",
                   "no paper value for this variant", "(measured − ours)/measured"):
        assert needle in md, needle
    f = comp["table6"]["models"]["1d"]["ours"]["psd_peak_hz"]
    assert f"{f['median']:.3f} [{f['min']:.3f}–{f['max']:.3f}]" in md
    # every figure linked from the report exists and is a real PNG
    for name in re.findall(r"!\[[^]]*\]\(([^)]+)\)", md):
        f = out / name
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 5000
    doc = json.loads((out / "reproduction.json").read_text())  # strict JSON (no NaN)
    assert set(doc["orderings"]) >= {"models_aws", "seats_aws", "seats_psd", "mass_falls", "speed_rises",
                                     "fig12_order"}
    for o in doc["orderings"].values():
        assert isinstance(o["holds"], bool) and o["claim"] and o["source"]
    runs = json.loads((out / "runs.json").read_text())
    assert len(runs) == comp["n_runs"] and comp["n_unique"] < comp["n_runs"]  # 1-D passive shared


def test_report_opens_with_the_verdicts(small):
    """REPORT.md starts with the claims table, one row per claim of the comparison, its verdict the
    comparison's, before any settings or detailed table."""
    comp, out = small
    md = (out / "REPORT.md").read_text().splitlines()
    assert next(ln for ln in md if ln.startswith("## ")).startswith("## Verdicts")
    i = next(k for k, ln in enumerate(md) if ln.startswith("| claim"))
    assert i < 10
    rows = md[i + 2: i + 2 + len(comp["orderings"])]
    for row, o in zip(rows, comp["orderings"].values(), strict=True):
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert cells[0] == f"{o['claim']} ({o['source']})"
        assert cells[3] == ("holds" if o["holds"] else "**fails**")
    n = sum(bool(o["holds"]) for o in comp["orderings"].values())
    assert f"Claims holding: ours {n} of {len(comp['orderings'])}." in md


def test_figures_psd_band_drum_line_and_data_range(small):
    drum = load_config().get("excitation.frequency_hz")  # from the config, not a literal
    for name in ("fig8d", "fig11c"):
        (ax,) = FIGS[name]["axes"]
        assert ax["xscale"] == "log" and ax["xlim"] == pytest.approx((0.5, 80.0))
        (line,) = [ln for ln in ax["lines"] if ln["gid"] == "drum"]
        assert line["x"] == [drum, drum] and str(drum).rstrip("0").rstrip(".") in line["label"]
        data = [ln for ln in ax["lines"] if ln["gid"] is None and len(ln["x"]) > 2]
        assert data
        ys = np.concatenate([ln["y"] for ln in data])
        xs = np.concatenate([ln["x"] for ln in data])
        assert xs.min() >= 0.5 and xs.max() <= 80.0 and xs.max() > drum  # the stored PSD reaches 80 Hz
        lo, hi = ax["ylim"]
        # the lowest point of any curve (its leakage floor below 1e-12 of its own maximum aside)
        floor = min(y[(y > 0) & (y >= 1e-12 * y.max())].min() for y in (ln["y"] for ln in data))
        assert lo <= floor and hi >= ys.max()  # every plotted point shown
        assert lo >= 0.2 * floor and hi <= 5 * ys.max()  # and the axis ends near the data
        assert ax["legend_outside"]


def test_figures_error_bars_are_the_seed_ci(small):
    comp, _ = small
    for g in ("fig12a", "fig12b"):
        _, ax_rms = FIGS[g]["axes"]
        assert ax_rms["legend_outside"] and "95 % CI" in ax_rms["legend_title"]
        curves = comp["fig12"][g]["curves"]
        for bars, seat in zip(ax_rms["containers"], curves, strict=True):
            assert bars == pytest.approx([2 * h for h in curves[seat]["a_rms_ci95_half"]], rel=1e-9)
    (ax,) = FIGS["fig8c"]["axes"]
    assert "95 % CI" in ax["legend_title"] and ax["legend_outside"]


def test_sensitivity_figure_is_signed_and_lists_unused_parameters(small):
    comp, _ = small
    axes = FIGS["sensitivity"]["axes"]
    (row,) = comp["sensitivity"]["parameters"]
    for ax in axes:
        ends = {b["gid"].split(":")[-1]: b for b in ax["bars"]}
        assert set(ends) == {"low", "high"} and ends["low"]["color"] != ends["high"]["color"]
        seat = ax["bars"][0]["gid"].split(":")[1]
        for run in row["runs"]:
            if run["seat"] == seat:
                assert ends[run["end"]]["width"] == pytest.approx(run["a_rms_change_pct"])  # signed
    unused = [x["key"] for x in comp["sensitivity"]["not_varied"] if x.get("not_used")]
    assert "controller.skyhook_c" in unused
    from compactor_ros.plots.labels import param_name

    assert {param_name(k) for k in unused} <= set(axes[0]["ylabels"])  # named, not by their config keys
    assert "controller.skyhook_c" not in axes[0]["ylabels"]
    assert axes[0]["texts"].count("  not used") == len(unused)


def test_calibration_bookkeeping():
    from compactor_ros.study.reproduction.analysis import calibration_changes

    cal = calibration_changes(load_config(overrides={"seat.passive.k_s": 20000.0, "seat.k_s": 15000.0,
                                                     "vehicle.drum_isolator.lumping_1d": "single",
                                                     "run.duration_s": 30.0}))
    ch = {c["key"]: c for c in cal["changes"]}
    assert set(ch) == {"seat.passive.k_s", "seat.k_s", "vehicle.drum_isolator.lumping_1d"}  # no run.*
    assert ch["seat.passive.k_s"]["admissible"] is True  # an estimate inside its range
    assert ch["seat.k_s"]["admissible"] is False  # Table 7: a value the paper prints
    assert ch["vehicle.drum_isolator.lumping_1d"]["admissible"] is True  # a documented reading
    cal = calibration_changes(load_config(overrides={"vehicle.mass.cab": 900.0}))
    assert cal["changes"][0]["admissible"] is False  # a 'paper' value


def test_cli_reproduce_quick_json(capsys, tmp_path):
    rc = cli_main(["reproduce", "--quick", "--duration", "4", "--seeds", "1", "--no-sensitivity",
                   "--no-figures", "--workers", "2", "--json", "--no-progress", "--out", str(tmp_path),
                   "--compare", str(CALIBRATED)])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["orderings"]) == {c.id for c in paper.ORDERINGS}  # every claim answered
    assert doc["settings"]["duration_s"] == 4.0 and doc["settings"]["seeds"] == 1
    assert doc["fig12"]["fig12a"]["curves"]["passive"]["x"] == [60.0, 85.0, 110.0]
    assert (tmp_path / "REPORT.md").is_file() and not list(tmp_path.glob("*.png"))
    assert doc["sensitivity"]["parameters"] == []
    # the calibrated set: its own full report, and a side-by-side section whose numbers are both runs'
    cal = json.loads((tmp_path / "calibrated" / "reproduction.json").read_text())
    assert cal["settings"]["config_source"].startswith(str(CALIBRATED))
    assert cal["settings"]["config_digest"] != doc["settings"]["config_digest"]
    sbs = doc["side_by_side"]
    rows = {r["item"]: r for r in sbs["rows"]}
    r = rows["3-D SPS: a_rms (eq 23)"]
    assert r["values"]["default"] == doc["table8"]["passive/ideal"]["ours"]["a_rms"]["mean"]
    assert r["values"]["calibrated"] == cal["table8"]["passive/ideal"]["ours"]["a_rms"]["mean"]
    assert r["values"]["default"] != r["values"]["calibrated"]  # different parameter sets, different runs
    r = rows["2-D SPS: PSD peak frequency"]
    assert r["paper"] == paper.TABLE6["2d"]["psd_peak_hz"].value
    assert r["values"]["calibrated"] == cal["table6"]["models"]["2d"]["ours"]["psd_peak_hz"]["median"]
    assert sbs["held"]["calibrated"] == sum(o["holds"] for o in cal["orderings"].values())
    keys = {c["key"] for c in cal["calibration"]["changes"]}
    assert {c["key"] for c in sbs["changes"]["calibrated"]} == keys
    # every claim carries a one-line mechanism for each parameter set
    for o in sbs["orderings"].values():
        assert set(o["mechanism"]) == {"default", "calibrated"} and all(o["mechanism"].values())
    # a calibrated set's fitted quantities are marked in-sample, the rest is out of sample
    from compactor_ros.study.reproduction.reproduce import fitted_quantities

    q = fitted_quantities(CALIBRATED)
    marked = {r["item"] for r in sbs["rows"] if "calibrated" in r["fitted_by"]}
    assert bool(marked) == bool(q)
    assert "side by side" in (tmp_path / "REPORT.md").read_text()


def test_cli_reproduce_errors(capsys, tmp_path, monkeypatch):
    assert cli_main(["reproduce", "--workers", "0", "--out", str(tmp_path)]) == 2
    assert "--workers" in capsys.readouterr().err
    assert cli_main(["reproduce", "--set", "seat.mas=90", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "seat.mas" in err and err.count("\n") == 1
    # an --out below a file: refused before the runs (was: every run done, then the error)
    import compactor_ros.study.reproduction.reproduce as study_reproduce

    def no_runs(*a, **k):
        raise AssertionError("the plan ran")

    monkeypatch.setattr(study_reproduce, "reproduce", no_runs)
    (tmp_path / "a_file").write_text("")
    assert cli_main(["reproduce", "--quick", "--no-compare", "--no-progress", "--out",
                     str(tmp_path / "a_file" / "rep")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("compactor reproduce: error: --out ") and err.count("\n") == 1, err
    # the same set compared twice: refused before the first of them runs (was: after it had run)
    paper_yaml = str(Path(__file__).resolve().parents[2] / "config" / "paper.yaml")
    assert cli_main(["reproduce", "--quick", "--no-progress", "--out", str(tmp_path / "dup"),
                     "--compare", paper_yaml, "--compare", paper_yaml]) == 2
    assert "a second parameter set named 'paper'" in capsys.readouterr().err
    assert not (tmp_path / "dup").exists()


def test_side_by_side_keeps_the_papers_value_apart_from_a_profile_named_paper():
    from compactor_ros.study.reproduction.analysis import side_by_side

    def comp(f):
        return {"table6": {"models": {"3d": {"ours": {"psd_peak_hz": {"mean": f}}}}, "pairs": {}},
                "table8": {}, "orderings": {}}

    s = side_by_side([comp(1.5), comp(2.5)], ["default", "paper"],
                     {"paper": {("3d", "passive", "psd_peak_hz")}})
    r = next(r for r in s["rows"] if r["item"] == "3-D SPS: PSD peak frequency")
    assert r["paper"] == paper.TABLE6["3d"]["psd_peak_hz"].value
    assert r["values"] == {"default": 1.5, "paper": 2.5}
    assert r["fitted_by"] == ["paper"]


def test_controller_readings_column_from_runs(small):
    """The Fig 11b readings column (variants.py) is computed from runs: one reading's SAC reduction
    re-simulated independently, the verdict recomputed from the rows, the section in REPORT.md."""
    from compactor_ros.study.reproduction import variants

    comp, out = small
    cr = comp["controller_readings"]
    assert cr["model"] == SMALL.seat_model and len(cr["rows"]) == len(variants.READINGS)
    assert cr["verdict"] == variants.verdict(cr["rows"])
    row = next(r for r in cr["rows"] if r["label"] == "deflection_rate / printed / semi-active")
    red = []
    for sd in (0, 1):
        sps = _single({"run.model": "1d", "run.seat": "passive", "run.seed": sd})[0]
        sac = _single({"run.model": "1d", "run.seat": "sac", "run.seed": sd, **row["overrides"]})[0]
        red.append(100 * (sps - sac) / sps)
    assert row["sac"]["aws_red_pct"] == pytest.approx(np.mean(red), rel=1e-9)
    assert row["sac"]["holds_aws"] == (abs(np.mean(red) - row["sac"]["paper_aws_red_pct"])
                                       <= cr["tolerance_pp"])
    text = (out / "REPORT.md").read_text()
    assert "## What controller Fig 11b implies" in text and cr["verdict"][1:] in text
    assert variants.markdown_table(cr["rows"]).splitlines()[2] in text
