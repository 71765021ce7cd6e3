"""Figures as a journal takes them: the artists (axis scales, labels, legend placement, error bars, notes)
and the files (format, resolution), checked on what the plots package draws, not on pixels.

The truths are independent of the drawing code: the configured drum frequency read from the config, error
bars equal to the numbers handed in, file signatures of the PNG/SVG/PDF formats, the pixel count of a
figure at twice the resolution, units typeset by hand.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from compactor_ros import plots
from compactor_ros.cli.main import build_parser
from compactor_ros.cli.main import main as cli_main
from compactor_ros.config import load_config
from compactor_ros.plots import labels

MAGIC = {"png": b"\x89PNG\r\n\x1a\n", "pdf": b"%PDF-", "svg": b"<?xml"}


@pytest.fixture
def captured(monkeypatch: pytest.MonkeyPatch) -> dict[str, dict]:
    """Every figure saved during the test, by file stem: the figure (rendered) before it is closed."""
    seen: dict[str, dict] = {}
    real = plots.save

    def spy(fig, path):
        fig.tight_layout()  # as save does, then the extents as drawn (before savefig changes the dpi)
        fig.canvas.draw()
        r = fig.canvas.get_renderer()
        arts = [*fig.axes, *(a.get_legend() for a in fig.axes if a.get_legend()), *fig.texts,
                *(a._left_title for a in fig.axes)]
        seen[Path(path).stem] = {"fig": fig, "axes": list(fig.axes), "texts": list(fig.texts),
                                 "extent": {id(x): x.get_window_extent(r).frozen() for x in arts}}
        return real(fig, path)

    monkeypatch.setattr(plots, "save", spy)
    yield seen
    plots.set_output()


def _legend_clear_of(fig_rec: dict, ax, leg=None) -> bool:
    """The legend's box does not overlap the axes' data area."""
    leg = leg if leg is not None else ax.get_legend()
    ext = fig_rec["extent"]
    return not ext[id(leg)].overlaps(ext[id(ax)])


def _simple_figure():
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.0, 3.0))
    ax.plot([0, 1], [0, 1])
    return fig


# --- the files: format and resolution -------------------------------------------------------------


@pytest.mark.parametrize("fmt", ["png", "svg", "pdf"])
def test_save_writes_the_chosen_format(tmp_path: Path, fmt: str) -> None:
    plots.set_output(fmt, 200)
    try:
        p = plots.save(_simple_figure(), tmp_path / "f.png")  # the suffix follows the format
    finally:
        plots.set_output()
    assert p == tmp_path / f"f.{fmt}" and p.read_bytes()[:5] == MAGIC[fmt][:5]
    if fmt == "svg":
        assert b"<svg" in p.read_bytes()[:2000]
    assert not (tmp_path / "f.png").exists() or fmt == "png"
    assert plots.output() == (plots.DEFAULT_FORMAT, plots.DEFAULT_DPI)


def test_dpi_sets_the_pixel_count_and_the_png_resolution(tmp_path: Path) -> None:
    from PIL import Image

    sizes = {}
    for dpi in (100, 200):
        plots.set_output("png", dpi)
        p = plots.save(_simple_figure(), tmp_path / f"d{dpi}.png")
        with Image.open(p) as im:
            sizes[dpi] = im.size
            assert im.info["dpi"] == pytest.approx((dpi, dpi), abs=0.5)  # the pHYs chunk
    plots.set_output()
    assert sizes[200][0] == pytest.approx(2 * sizes[100][0], abs=3)  # twice the dpi, twice the pixels
    assert sizes[200][1] == pytest.approx(2 * sizes[100][1], abs=3)


def test_vector_files_are_reproducible_and_embed_truetype(tmp_path: Path) -> None:
    plots.set_output("pdf")
    a = plots.save(_simple_figure(), tmp_path / "a.pdf").read_bytes()
    b = plots.save(_simple_figure(), tmp_path / "b.pdf").read_bytes()
    plots.set_output("svg")
    c = plots.save(_simple_figure(), tmp_path / "c.svg").read_bytes()
    d = plots.save(_simple_figure(), tmp_path / "d.svg").read_bytes()
    plots.set_output()
    assert a == b and c == d  # no dates, no random ids
    assert b"/FontFile2" in a and b"/Subtype /Type3" not in a  # TrueType embedded, not Type 3


def test_set_output_refuses_what_it_cannot_write() -> None:
    with pytest.raises(ValueError, match="png, svg, pdf"):
        plots.set_output("jpg")
    with pytest.raises(ValueError, match="dpi"):
        plots.set_output("png", 10)
    assert plots.output() == (plots.DEFAULT_FORMAT, plots.DEFAULT_DPI)


def test_every_command_with_figures_gets_format_and_dpi_once() -> None:
    from compactor_ros.cli import _args

    assert _args.FIGURE_FORMATS == plots.FORMATS and _args._DPI_RANGE == plots.DPI_RANGE
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        opts = {o for a in p._actions for o in a.option_strings}
        draws = bool(opts & {"--plot", "--report", "--no-figures"})
        assert ("--format" in opts) == draws and ("--dpi" in opts) == draws, name
    for name in ("sim", "analyze", "sweep", "optimize", "reproduce", "calibrate"):
        assert "--format" in {o for a in sub.choices[name]._actions for o in a.option_strings}, name


def test_cli_sim_plot_as_svg_and_pdf(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for fmt in ("svg", "pdf"):
        out = tmp_path / fmt
        rc = cli_main(["sim", "--rig", "sweep", "--seat", "passive", "--duration", "20", "--json", "--plot",
                       str(out), "--format", fmt, "--dpi", "300"])
        s = json.loads(capsys.readouterr().out)
        assert rc == 0 and s["plots"]["transmissibility"] == str(out / f"transmissibility.{fmt}")
        assert (out / f"transmissibility.{fmt}").read_bytes()[:5] == MAGIC[fmt][:5]
        assert not list(out.glob("*.png"))
    assert plots.output() == (plots.DEFAULT_FORMAT, plots.DEFAULT_DPI)  # reset after the command


@pytest.mark.parametrize(("argv", "needle"), [
    (["--dpi", "20"], "argument --dpi: must be within 50-1200"),
    (["--dpi", "x"], "argument --dpi: not a number"),
    (["--format", "jpg"], "argument --format: invalid choice"),
])
def test_cli_refuses_a_bad_format_or_dpi(tmp_path: Path, capsys: pytest.CaptureFixture[str], argv, needle
                                          ) -> None:
    with pytest.raises(SystemExit) as e:
        cli_main(["sim", "--rig", "sweep", "--plot", str(tmp_path), *argv])
    assert e.value.code == 2 and needle in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


# --- labels -----------------------------------------------------------------------------------------


def test_units_are_typeset() -> None:
    cases = {"m/s^2": "m/s²", "m/s^1.75": "m/s¹·⁷⁵", "kg m^2": "kg m²", "N s^2/m^2": "N s²/m²",
             "m^2/s^3": "m²/s³", "N/m^(n+1)": "N/m⁽ⁿ⁺¹⁾", "m/s^2/sqrt(Hz)": "m/s²/√Hz", "-": "", "": "",
             "N s/m": "N s/m"}
    for raw, shown in cases.items():
        assert labels.unit_text(raw) == shown, raw
    assert labels.param_label("seat.mass", "kg") == "Seat + driver mass [kg]"
    assert labels.metric_label("a_rms") == "Seat acceleration r.m.s. [m/s²]"
    assert labels.axis_label("Crest factor", "-") == "Crest factor"


def test_every_design_key_of_the_config_has_a_name() -> None:
    """Every key a sweep, the sensitivity study or a design search varies (one with a range, or an
    estimate with choices) has a human name in the one table."""
    cfg = load_config()
    missing = []
    for key, rec in cfg.params.items():
        varied = rec.range is not None or (rec.choices is not None and rec.tag == "estimate")
        if varied and key not in labels.PARAMS and not key.startswith(("run.", "comfort.", "terrain.n_")):
            missing.append(key)
    assert not missing, f"add to compactor_ros/plots/labels.py PARAMS: {missing}"


# --- the generic figures ------------------------------------------------------------------------------


def test_metric_lines_log_axis_error_bars_and_legend(tmp_path: Path, captured: dict) -> None:
    curves = {"Passive (SPS)": {"x": [60, 85, 110], "a_w": [1.8, 1.4, 1.1], "a_rms": [2.7, 2.2, 1.7],
                                "a_w_err": [0.8, 0.5, 0.4], "a_rms_err": [1.2, 0.8, 0.6]},
              "NSS": {"x": [60, 85, 110], "a_w": [0.16, 0.12, 0.09], "a_rms": [0.25, 0.18, 0.14],
                      "a_w_err": [0.07, 0.05, 0.04], "a_rms_err": [0.1, 0.07, 0.06]}}
    plots.plot_metric_lines(tmp_path / "m.png", curves, labels.param_label("seat.mass", "kg"), "t",
                            err_label="95 % CI")
    rec = captured["m"]
    a_w, a_rms = rec["axes"]
    assert a_w.get_yscale() == "log" and a_rms.get_yscale() == "log"  # NSS a decade below SPS
    assert a_w.get_xscale() == "linear"
    assert a_w.get_xlabel() == "Seat + driver mass [kg]"
    assert a_rms.get_ylabel() == "Seat acceleration r.m.s. [m/s²]" and "eq" not in a_rms.get_ylabel()
    for c, (_, cv) in zip(a_rms.containers, curves.items(), strict=True):
        segs = c.lines[2][0].get_segments()
        assert [s[1][1] - s[0][1] for s in segs] == pytest.approx([2 * e for e in cv["a_rms_err"]])
    assert _legend_clear_of(rec, a_rms) and _legend_clear_of(rec, a_w, a_rms.get_legend())
    # within a decade: linear
    near = {"a": {"x": [1, 2], "a_w": [0.5, 1.0], "a_rms": [0.6, 0.9]}}
    plots.plot_metric_lines(tmp_path / "n.png", near, "x", "t")
    assert [ax.get_yscale() for ax in captured["n"]["axes"]] == ["linear", "linear"]


def test_psd_overlay_band_drum_line_and_legend_above(tmp_path: Path, captured: dict) -> None:
    f = np.arange(0.0, 100.0, 0.1)
    g = 1.0 / (1.0 + (f - 2.0) ** 2)
    plots.psd_overlay(tmp_path / "p.png", {"a": (f, g), "b": (f, 0.1 * g)}, title="t", drum_hz=35.0,
                      note="Welch, Hann")
    rec = captured["p"]
    (ax,) = rec["axes"]
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    assert ax.get_xlim() == pytest.approx((0.5, 80.0))
    (drum,) = [ln for ln in ax.get_lines() if ln.get_gid() == "drum"]
    assert list(drum.get_xdata()) == [35.0, 35.0]
    assert _legend_clear_of(rec, ax)
    lb, ab = rec["extent"][id(ax.get_legend())], rec["extent"][id(ax)]
    assert lb.y0 >= ab.y1 - 1 and lb.width <= ab.width + 2  # above the data, no wider than it


def _csv(path: Path, fs: float = 200.0, dur: float = 30.0) -> Path:
    t = np.arange(int(fs * dur)) / fs
    rng = np.random.default_rng(3)
    seat = np.sin(2 * np.pi * 5.0 * t) + 0.05 * rng.standard_normal(t.size)
    np.savetxt(path, np.column_stack([t, seat]), delimiter=",", header="t,seat_z", comments="")
    return path


@pytest.mark.parametrize("drum", [None, 30.0])
def test_analyze_psd_figure_spans_the_band_with_the_configured_drum_line(
        tmp_path: Path, captured: dict, capsys: pytest.CaptureFixture[str], drum: float | None) -> None:
    csv = _csv(tmp_path / "rec.csv")
    sets = ["--set", f"excitation.frequency_hz={drum}"] if drum else []
    rc = cli_main(["analyze", str(csv), "--seat-column", "seat_z", "--gravity", "removed", "--plot",
                   str(tmp_path / "fig"), *sets])
    capsys.readouterr()
    assert rc == 0
    want = drum if drum else load_config().get("excitation.frequency_hz")
    rec = captured["psd_overlay"]
    (ax,) = rec["axes"]
    assert ax.get_xscale() == "log" and ax.get_xlim() == pytest.approx((0.5, 80.0))
    (line,) = [ln for ln in ax.get_lines() if ln.get_gid() == "drum"]
    assert list(line.get_xdata()) == [want, want] and f"{want:g} Hz" in line.get_label()
    assert ax.get_xlabel() == "Frequency [Hz]" and _legend_clear_of(rec, ax)
    for stem in ("rec_time", "rec_running_rms"):
        r = captured[stem]
        legs = [a.get_legend() for a in r["axes"] if a.get_legend() is not None]
        assert all(_legend_clear_of(r, a, lg) for lg in legs for a in r["axes"]), stem


def test_stacked_time_history_names_its_panels_and_keeps_the_gap_legend_clear(tmp_path: Path, captured: dict
                                                                              ) -> None:
    t = np.arange(0, 20, 0.01)
    plots.time_history(tmp_path / "th.png", t, {"Seat acceleration": np.sin(t), "Weighted": np.cos(t)},
                       title="t", stacked=True, spans=[(7.0, 0.5)], span_label="gap in the stamps")
    rec = captured["th"]
    top, bottom = rec["axes"]
    assert top.get_title(loc="left") == "Seat acceleration" and bottom.get_title(loc="left") == "Weighted"
    leg = top.get_legend()
    assert [x.get_text() for x in leg.get_texts()] == ["gap in the stamps"]
    ext = rec["extent"]
    assert not ext[id(leg)].overlaps(ext[id(top._left_title)])  # the panel's name stays readable
    assert all(_legend_clear_of(rec, ax, leg) for ax in (top, bottom))


# --- transmissibility ------------------------------------------------------------------------------


def _tr(threshold: float | None = 0.8, warnings: list | None = None) -> dict:
    f = np.arange(1, 201) * 0.1
    h = 1.0 / (1.0 - (f / 2.0) ** 2 + 0.6j * f / 2.0)
    coh = np.full(f.size, 0.99)
    coh[0] = 0.3  # a lone incoherent bin at the lower edge
    coh[100:110] = 0.5
    tr = {"freq_hz": f, "magnitude": np.abs(h), "phase_deg": np.angle(h, deg=True), "coherence": coh,
          "method": {"window": "hann", "segment_s": 10.0, "overlap": 0.75, "df_hz": 0.1, "averages": 21}}
    if threshold is not None:
        tr["coherence_threshold"] = threshold
    if warnings is not None:
        tr["warnings"] = warnings
    return tr


def test_transmissibility_grey_bins_are_named_and_warnings_shown(tmp_path: Path, captured: dict) -> None:
    from compactor_ros.plots.transfer import sim_transmissibility_figure

    s = {"model": "3d", "seed": 0, "seat": "nss", "duration_s": 60.0}
    w = [{"code": "END_STOP_CONTACT", "message": "the seat hit its end-stops in 3 % of the time"},
         {"code": "LOW_COHERENCE", "message": "coherence below 0.8 in 5 % of the band"}]
    sim_transmissibility_figure(tmp_path, s, _tr(0.8, w), min_coherence=0.9)
    rec = captured["transmissibility"]
    ax_m, _, ax_c = rec["axes"]
    leg = ax_m.get_legend()
    texts = [t.get_text() for t in leg.get_texts()]
    assert any("γ² < 0.8" in t for t in texts), texts  # the estimate's own threshold, not the 0.9 passed
    (i,) = [k for k, t in enumerate(texts) if "γ²" in t]
    grey_colour = leg.legend_handles[i].get_color()
    est = next(ln for ln in ax_m.get_lines() if ln.get_label() == "H1 estimate")
    assert grey_colour != est.get_color()
    # the lone incoherent bin at 0.1 Hz is a grey dot, inside the axes
    dots = [ln for ln in ax_m.get_lines() if ln.get_marker() == "o" and ln.get_color() == grey_colour
            and len(ln.get_xdata())]
    assert any(0.1 in list(ln.get_xdata()) for ln in dots)
    assert ax_m.get_xlim()[0] < 0.1
    (note,) = [t for t in rec["texts"] if t.get_gid() == "note"]
    assert "END_STOP_CONTACT" in note.get_text() and "LOW_COHERENCE" in note.get_text()
    nb, cb = rec["extent"][id(note)], rec["extent"][id(ax_c)]
    assert nb.y1 <= cb.y0  # under the panels, over no data
    assert _legend_clear_of(rec, ax_m)
    assert ax_m.get_xscale() == "log" and ax_m.get_yscale() == "log"
    assert "Transmissibility" in ax_m.get_ylabel() and ax_c.get_xlabel() == "Frequency [Hz]"
    assert "NSS seat" in rec["fig"]._suptitle.get_text() and "3-D model" in rec["fig"]._suptitle.get_text()


def test_transmissibility_without_warnings_key_or_bad_bins(tmp_path: Path, captured: dict) -> None:
    from compactor_ros.plots.transfer import sim_transmissibility_figure

    tr = _tr(None)
    tr["coherence"] = np.full(len(tr["freq_hz"]), 0.99)
    sim_transmissibility_figure(tmp_path, {"model": "rig", "rig": "sweep", "seat": "passive",
                                           "duration_s": 60.0}, tr, min_coherence=0.9)
    rec = captured["transmissibility"]
    assert not [t for t in rec["texts"] if t.get_gid() == "note"]
    texts = [t.get_text() for t in rec["axes"][0].get_legend().get_texts()]
    assert not any("γ²" in t for t in texts)  # no grey bins: no grey legend entry


# --- the command figures --------------------------------------------------------------------------


def test_sweep_figure_labels_and_log_axis(tmp_path: Path, captured: dict) -> None:
    from compactor_ros.plots.sweep import sweep_plot

    ax0 = SimpleNamespace(key="seat.mass", label="seat.mass", unit="kg")
    grid = SimpleNamespace(axes=(ax0,), seeds=(0, 1, 2), base=SimpleNamespace(get=lambda k: "3d"))
    agg = [{"seat": s, "seat.mass": m, "a_w_mean": v * m / 85, "a_rms_mean": 1.5 * v * m / 85,
            "a_w_ci95_half": 0.1 * v, "a_rms_ci95_half": 0.15 * v}
           for s, v in (("passive", 1.0), ("nss", 0.05)) for m in (60.0, 85.0, 110.0)]
    sweep_plot(tmp_path, grid, agg)
    rec = captured["sweep_seat_mass"]
    a, b = rec["axes"]
    assert a.get_xlabel() == "Seat + driver mass [kg]" and a.get_yscale() == "log"
    assert [t.get_text() for t in b.get_legend().get_texts()] == ["Passive (SPS)", "NSS"]
    assert "3-D model" in rec["fig"]._suptitle.get_text()
    segs = b.containers[1].lines[2][0].get_segments()
    assert [s[1][1] - s[0][1] for s in segs] == pytest.approx([2 * 0.15 * 0.05] * 3)


def _opt_res(ci: bool) -> dict:
    pts = []
    for i, (k, c) in enumerate(((15000, 700), (8000, 300), (20000, 1200), (5000, 100))):
        per = [0.5 + 0.1 * i, 0.7 + 0.1 * i]
        p = {"x": {"seat.passive.k_s": k, "seat.passive.c_s": c}, "objective": float(np.mean(per)),
             "objective_per_seed": per, "travel_rms_m": 0.008 + 0.002 * i, "feasible": i != 3}
        if ci:
            p["objective_ci95_half"] = 0.05 * (i + 1)
        pts.append(p)
    return {"points": pts, "objective": "a_w", "objective_unit": "m/s^2", "pareto": [0, 1], "start": pts[0],
            "optimum": pts[1], "limits": {"travel_rms_m": 0.02}, "model": "1d", "seat": "passive",
            "seeds": [0, 1], "params": [{"key": "seat.passive.k_s", "unit": "N/m"},
                                        {"key": "seat.passive.c_s", "unit": "N s/m"}]}


@pytest.mark.parametrize("ci", [False, True])
def test_optimize_tradeoff_has_error_bars_on_the_seed_mean(tmp_path: Path, captured: dict, ci: bool) -> None:
    from compactor_ros.plots.optimize import plot_tradeoff

    res = _opt_res(ci)
    plot_tradeoff(tmp_path / "optimize_tradeoff.png", res)
    rec = captured["optimize_tradeoff"]
    ax, bx = rec["axes"][:2]
    lengths = sorted(s[1][1] - s[0][1] for c in ax.containers if getattr(c, "has_yerr", False)
                     for s in c.lines[2][0].get_segments())
    if ci:
        want = [2 * p["objective_ci95_half"] for p in res["points"]]
        assert "95 % CI" in ax.get_legend().get_title().get_text()
    else:
        want = [max(p["objective_per_seed"]) - min(p["objective_per_seed"]) for p in res["points"]]
        assert "range" in ax.get_legend().get_title().get_text()
    assert lengths == pytest.approx(sorted(want))
    assert ax.get_ylabel() == "Weighted acceleration a_w [m/s²]"
    assert bx.get_xlabel() == "Seat spring stiffness k_s [N/m]"
    assert bx.get_ylabel() == "Seat damping c_s [N s/m]"
    assert _legend_clear_of(rec, ax) and _legend_clear_of(rec, bx)


def test_log_axes_are_labelled_in_plain_text(tmp_path: Path) -> None:
    """A log axis on matplotlib's default labels (10^k in mathtext) gets the same labels as plain text when
    saved (unicode superscripts): each decade tick reads 10 with its exponent, and nothing is set in
    mathtext. An axis with its own formatter (log_ticks: 0.5, 1, 2, 5) keeps it."""
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(6.0, 3.0))
    a.semilogy([1.0, 2.0, 3.0], [1e-12, 1e-6, 1.0])
    b.semilogx([0.5, 80.0], [1.0, 2.0])
    plots.log_ticks(b.xaxis)
    own = b.xaxis.get_major_formatter()
    plots.save(fig, tmp_path / "log.png")
    fmt = a.yaxis.get_major_formatter()
    assert [fmt(10.0**e) for e in (-12, -3, 0, 2)] == ["10⁻¹²", "10⁻³", "10⁰", "10²"]
    assert fmt(2e-3) == "0.002"  # not a decade: the number
    drawn = [t.get_text() for t in a.get_yticklabels() if t.get_text()]
    assert drawn and all("$" not in t for t in drawn) and any(t.startswith("10") for t in drawn)
    assert b.xaxis.get_major_formatter() is own
