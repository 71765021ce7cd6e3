"""Every figure the package draws (matplotlib, Agg backend); nothing else imports matplotlib.

This module: the generic plots (time history, running r.m.s., PSD overlay, metric lines) and :func:`save`,
which every figure goes through. Submodules by command: ``analyze`` (``compactor analyze --plot``),
``sweep``, ``reproduction`` (Fig 8c/8d, 11b/11c, 12a/12b, sensitivity), ``calibration`` (the calibration
report), ``optimize`` (the trade-off figure) and ``transfer`` (transmissibility: ``compactor sim --plot``
and the calibration report). Every function takes plain data, writes one figure and returns its path.

What a journal asks of a figure, in one place: the file format and resolution (:func:`set_output`, the
``--format png|svg|pdf`` and ``--dpi`` of every command that draws; TrueType fonts in PDF, no dates in
SVG/PDF), axis names with units from :mod:`compactor_ros.plots.labels` (never a config key or an equation
number), logarithmic axes where the data span a decade (:func:`log_axis_if_decades`), legends above or
beside the data (:func:`legend_above`, :func:`legend_right`), error bars on every mean over seeds, and the
warnings a result came with in a note under the axes (:func:`note_box`). Nothing here computes a metric or
imports ``compactor_ros.study``.
The commands import this package only when they draw: its import (matplotlib) took 0.5 s, 3-4x
``python -c "import numpy"``, on the development machine.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import matplotlib.ticker
import numpy as np

__all__ = ["DEFAULT_DPI", "DEFAULT_FORMAT", "DPI_RANGE", "FORMATS", "legend_above", "legend_right",
           "log_axis_if_decades", "log_ticks", "note_box", "output", "plot_metric_lines", "psd_overlay",
           "running_rms_plot", "save", "set_output", "time_history"]

#: File formats ``save`` writes (``--format``): raster PNG, or vector SVG / PDF for print.
FORMATS = ("png", "svg", "pdf")
DEFAULT_FORMAT = "png"
#: Resolution of raster output [dots per inch] (``--dpi``; in SVG/PDF it applies to raster parts only).
DEFAULT_DPI = 150.0
DPI_RANGE = (50.0, 1200.0)
_SIZE = (9.0, 4.8)
_output: dict[str, Any] = {"format": DEFAULT_FORMAT, "dpi": DEFAULT_DPI}

# Journal figure conventions: TrueType (Type 42) fonts embedded in PDF/PS, not Type 3; SVG ids and PDF
# files free of dates and random salts, so that the same figure gives the same bytes.
matplotlib.rcParams.update({
    "pdf.fonttype": 42, "ps.fonttype": 42, "svg.hashsalt": "compactor_ros", "font.size": 9.0,
    "axes.titlesize": 10.0, "axes.labelsize": 9.0, "xtick.labelsize": 8.0, "ytick.labelsize": 8.0,
    "legend.fontsize": 8.0, "figure.titlesize": 10.5, "savefig.pad_inches": 0.05,
})
_METADATA: dict[str, dict[str, Any]] = {"png": {}, "svg": {"Date": None},
                                        "pdf": {"CreationDate": None, "ModDate": None}}


def set_output(format: str | None = None, dpi: float | None = None) -> None:
    """Choose the file format and raster resolution of every figure written after this call (``None``:
    the default, PNG at :data:`DEFAULT_DPI`). Raises ValueError for an unknown format or a dpi outside
    :data:`DPI_RANGE`."""
    fmt = (format or DEFAULT_FORMAT).lower()
    if fmt not in FORMATS:
        raise ValueError(f"figure format must be one of {', '.join(FORMATS)}, got {format!r}")
    d = DEFAULT_DPI if dpi is None else float(dpi)
    if not (math.isfinite(d) and DPI_RANGE[0] <= d <= DPI_RANGE[1]):
        raise ValueError(f"dpi must be within {DPI_RANGE[0]:g}-{DPI_RANGE[1]:g}, got {dpi!r}")
    _output.update(format=fmt, dpi=d)


def output() -> tuple[str, float]:
    """The (format, dpi) figures are written with."""
    return str(_output["format"]), float(_output["dpi"])


def save(fig: Any, path: str | Path) -> Path:
    """Write ``fig`` in the chosen format (:func:`set_output`; the suffix of ``path`` is replaced by the
    format's), parent directory created, and close it. Returns the path written."""
    fmt, dpi = output()
    p = Path(path).with_suffix(f".{fmt}")
    p.parent.mkdir(parents=True, exist_ok=True)
    for ax in fig.get_axes():
        plain_log_labels(ax.xaxis)
        plain_log_labels(ax.yaxis)
    fig.tight_layout()
    fig.savefig(p, format=fmt, dpi=dpi, bbox_inches="tight",  # keeps legends placed outside the axes
                metadata=_METADATA[fmt])
    plt.close(fig)
    return p


def legend_above(ax: Any, handles: Sequence[Any] | None = None, labels: Sequence[str] | None = None, *,
                 ncol: int | None = None, title: str | None = None, **kw: Any) -> Any:
    """A legend above the axes, as wide as they are (never over the data, never narrowing it); give the
    figure its title with ``fig.suptitle`` (an axes title would sit under the legend)."""
    if handles is None:
        handles, labels = ax.get_legend_handles_labels()
    n = len(handles)
    cols = ncol if ncol is not None else max(1, min(n, 3))
    return ax.legend(handles, labels, loc="lower left", bbox_to_anchor=(0.0, 1.02, 1.0, 0.2), mode="expand",
                     ncol=cols, title=title, title_fontsize=7.5, borderaxespad=0.0, **kw)


def legend_right(ax: Any, handles: Sequence[Any] | None = None, labels: Sequence[str] | None = None, *,
                 title: str | None = None, **kw: Any) -> Any:
    """A legend outside the axes, right of the data, top-aligned."""
    if handles is None:
        handles, labels = ax.get_legend_handles_labels()
    return ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1.0), title=title,
                     title_fontsize=7.5, borderaxespad=0.0, **kw)


def _tick_text(v: float, _: Any = None) -> str:
    return f"{v:g}"


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _decade_text(v: float, _: Any = None) -> str:
    """10⁻³ for a decade (unicode superscripts: plain text, no mathtext parse), else the number."""
    if v > 0:
        e = round(math.log10(v))
        if abs(v - 10.0**e) <= 1e-9 * v:
            return "10" + str(e).translate(_SUPERSCRIPT)
    return f"{v:g}"


def plain_log_labels(axis: Any) -> None:
    """A log axis still on matplotlib's default labels (10^k set in mathtext, a parse per label and
    figure: a fifth of a report's drawing time) labelled the same way in plain text."""
    ticker = matplotlib.ticker
    if axis.get_scale() != "log":
        return
    major, minor = axis.get_major_formatter(), axis.get_minor_formatter()
    if type(major) is ticker.LogFormatterSciNotation:
        axis.set_major_formatter(ticker.FuncFormatter(_decade_text))
    if type(minor) is ticker.LogFormatterSciNotation:
        axis.set_minor_formatter(ticker.LogFormatter(labelOnlyBase=minor.labelOnlyBase,
                                                     minor_thresholds=minor.minor_thresholds))


def log_ticks(axis: Any) -> None:
    """Label a logarithmic axis at 1-2-5 steps (0.1, 0.2, 0.5, 1, 2, ...) in plain numbers, not 10^k,
    when it spans less than four decades; decades only beyond."""
    lo, hi = sorted(axis.get_view_interval())
    if lo > 0 and hi / lo < 1e4:
        axis.set_major_locator(matplotlib.ticker.LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
        axis.set_major_formatter(matplotlib.ticker.FuncFormatter(_tick_text))
        axis.set_minor_formatter(matplotlib.ticker.NullFormatter())


def log_axis_if_decades(ax: Any, values: Any, axis: str = "y", ratio: float = 10.0) -> bool:
    """Make ``axis`` logarithmic when the positive finite ``values`` drawn on it span ``ratio`` or more
    (a curve a decade below another would sit flat on zero on a linear axis). Returns whether it did."""
    v = np.asarray([x for x in np.ravel(np.asarray(values, dtype=float)) if math.isfinite(x) and x > 0])
    if v.size < 2 or v.max() / v.min() < ratio:
        return False
    (ax.set_yscale if axis == "y" else ax.set_xscale)("log")
    return True


def note_box(fig: Any, lines: Sequence[str], *, title: str = "Note", width: int = 120) -> Any:
    """A framed note under the figure (outside every axes): e.g. the warnings the data came with."""
    import textwrap

    body = "\n".join(textwrap.fill(ln, width, subsequent_indent="    ") for ln in lines)
    return fig.text(0.01, -0.01, f"{title}:\n{body}", ha="left", va="top", fontsize=7.5, gid="note",
                    bbox={"boxstyle": "round,pad=0.4", "fc": "#fff6d5", "ec": "#b08800", "lw": 0.8})


def time_history(path: str | Path, t: np.ndarray, series: Mapping[str, np.ndarray], *, title: str,
                 ylabel: str | Sequence[str] = "Acceleration [m/s²]", xlabel: str = "Time [s]",
                 note: str | None = None, stacked: bool = False,
                 spans: Sequence[tuple[float, float]] = (), span_label: str = "gap") -> Path:
    """Line plot of one or more signals against time.

    Parameters
    ----------
    path
        Output file (its suffix is set by :func:`save`).
    t
        Time [s], shared by all series (or a mapping entry may be a (t, y) pair).
    series
        ``{label: y}`` or ``{label: (t, y)}``.
    ylabel
        The y-axis label, or one per series when ``stacked``.
    stacked
        One panel per series (shared time axis), each named above its top left corner, instead of
        overlaying them.
    spans
        (start [s], length [s]) intervals to shade, e.g. gaps in the recording.
    """
    n = len(series) if stacked else 1
    fig, axes = plt.subplots(n, 1, figsize=(_SIZE[0], _SIZE[1] if n == 1 else 2.6 * n + 0.6),
                             sharex=True, squeeze=False)
    ylabels = [ylabel] * n if isinstance(ylabel, str) else list(ylabel)
    for k, (label, y) in enumerate(series.items()):
        ax = axes[k if stacked else 0, 0]
        tt, yy = (y[0], y[1]) if isinstance(y, tuple) else (t, y)
        ax.plot(tt, yy, lw=0.6, label=label, color=f"C{k}")
        if stacked:
            ax.set_title(label, loc="left", fontsize=8.5)
    for i, row in enumerate(axes[:, 0]):
        for m, (a, b) in enumerate(spans):
            row.axvspan(a, a + b, color="C3", alpha=0.2, label=span_label if m == 0 else None)
        row.set_ylabel(ylabels[min(i, len(ylabels) - 1)])
        row.grid(True, alpha=0.3)
    top = axes[0, 0]
    if (not stacked and len(series) > 1) or note or spans:
        handles, labels = top.get_legend_handles_labels()
        if stacked:  # the series are named by their panels; the legend keeps the shading only
            keep = [i for i, lab in enumerate(labels) if lab == span_label]
            handles, labels = [handles[i] for i in keep], [labels[i] for i in keep]
        if stacked and handles and not note:  # on the title line of the top panel, right of its name
            top.legend(handles, labels, loc="lower right", bbox_to_anchor=(1.0, 1.0), borderaxespad=0.1,
                       ncol=len(handles), frameon=False)
        elif handles or note:
            legend_above(top, handles, labels, title=note)
    axes[-1, 0].set_xlabel(xlabel)
    fig.suptitle(title)
    return save(fig, path)


def psd_overlay(path: str | Path, curves: Mapping[str, tuple[np.ndarray, np.ndarray]], *, title: str,
                f_max: float = 80.0, mark_hz: float | None = None, note: str | None = None,
                ylabel: str = "PSD of the seat acceleration [m²/s³]", f_min: float | None = 0.5,
                log_f: bool = True, drum_hz: float | None = None, mark_label: str | None = None) -> Path:
    """Overlay of PSDs on a log y axis, with vertical lines at ``mark_hz`` and at the drum frequency.

    ``curves`` maps a label to (f [Hz], G). The x axis runs from ``f_min`` (None: 0, or the first
    positive bin with ``log_f``) to ``f_max`` [Hz], logarithmic with ``log_f`` (the default: 0.5-80 Hz,
    the W_k band and the drum line). The y range comes from the data shown: from half the smallest
    positive value in the band (leakage floors below 1e-12 of the maximum ignored) to twice the largest.
    ``drum_hz`` (the configured drum frequency; None or 0 = no line) is drawn as a labelled dotted line,
    ``mark_hz`` as a dashed one named ``mark_label``. ``note`` (window, Δf, averages, raw/weighted) titles
    the legend, which sits above the axes, as wide as they are.
    """
    fig, ax = plt.subplots(figsize=_SIZE)
    lo_f = float(f_min) if f_min is not None else 0.0
    top, floor = 0.0, math.inf
    for label, (f, g) in curves.items():
        f, g = np.asarray(f, dtype=float), np.asarray(g, dtype=float)
        m = (f > 0) & (f >= lo_f) & (f <= f_max)
        if not np.any(m):
            continue
        gm = g[m]
        top = max(top, float(np.max(gm)))
        pos = gm[gm > 0]
        if pos.size:
            floor = min(floor, float(np.min(pos[pos >= 1e-12 * np.max(pos)])))
        ax.plot(f[m], np.maximum(gm, 1e-30), lw=1.0, label=label)
    ax.set_yscale("log")
    if top > 0 and math.isfinite(floor):
        ax.set_ylim(bottom=0.5 * floor, top=2.0 * top)
    if mark_hz is not None:
        ax.axvline(mark_hz, color="0.45", ls="--", lw=0.8, label=mark_label or f"{mark_hz:g} Hz", gid="mark",
                   zorder=1)
    if drum_hz and (lo_f <= drum_hz <= f_max):
        ax.axvline(drum_hz, color="k", ls=":", lw=1.2, label=f"drum excitation {drum_hz:g} Hz", gid="drum",
                   zorder=1)  # black: no curve colour of the cycle
    if log_f:
        ax.set_xscale("log")
        first = min((float(np.min(np.asarray(f)[np.asarray(f) > 0])) for f, _ in curves.values()
                     if np.any(np.asarray(f) > 0)), default=0.1)
        x0 = lo_f if lo_f > 0 else first
        ax.set_xlim(x0, f_max)
        ticks = [t for t in (0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100, 200, 500) if x0 <= t <= f_max]
        ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    else:
        ax.set_xlim(lo_f, f_max)
    ax.set_xlabel("Frequency [Hz]")
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)
    legend_above(ax, title=note)
    fig.suptitle(title)
    return save(fig, path)


def running_rms_plot(path: str | Path, t: np.ndarray, rms: np.ndarray, *, mtvv: float, title: str,
                     a_w: float | None = None, method: str = "linear, τ = 1 s",
                     weighted: np.ndarray | None = None) -> Path:
    """Running r.m.s. [m/s²] against time with the MTVV (its maximum) and the overall a_w marked."""
    fig, ax = plt.subplots(figsize=_SIZE)
    if weighted is not None:
        ax.plot(t, weighted, lw=0.4, color="0.75", label="weighted acceleration a_w(t)")
    ax.plot(t, rms, lw=1.2, label=method if "r.m.s." in method else f"running r.m.s. ({method})")
    k = int(np.argmax(rms))
    ax.axhline(mtvv, color="C3", ls="--", lw=0.9, label=f"MTVV = {mtvv:.3f} m/s²")
    ax.plot([t[k]], [rms[k]], "o", color="C3")
    if a_w is not None:
        ax.axhline(a_w, color="C2", ls=":", lw=0.9, label=f"a_w = {a_w:.3f} m/s²")
    ax.set_xlabel("Time [s]")
    ax.set_ylabel("Weighted acceleration [m/s²]")
    ax.grid(True, alpha=0.3)
    legend_above(ax, ncol=2)
    fig.suptitle(title)
    return save(fig, path)


def plot_metric_lines(path: str | Path, curves: Mapping[str, Mapping[str, Any]], xlabel: str, title: str,
                      metrics: Sequence[tuple[str, str]] | None = None, err_label: str | None = None,
                      log_x: bool | None = None) -> Path:
    """Side-by-side panels of metric vs parameter, one line per curve, optional error bars.

    ``curves[label]`` holds ``x`` and, per metric, a list of means; ``<metric>_err`` (optional) gives
    symmetric error bars (e.g. the 95 % CI half-width over seeds), which ``err_label`` names in the
    legend title. ``metrics``: (metric, y label) pairs, default a_w and the plain r.m.s. with the labels of
    :mod:`compactor_ros.plots.labels`. A panel whose values span a decade or more gets a logarithmic y
    axis (a seat ten times quieter than another would sit flat on zero on a linear one); ``log_x``: the x
    axis too (None: when the x values span two decades). One legend for all panels, outside the axes
    (right of the last panel).
    """
    from compactor_ros.plots.labels import metric_label

    if metrics is None:
        metrics = (("a_w", metric_label("a_w")), ("a_rms", metric_label("a_rms")))
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.6 * len(metrics) + 1.8, 3.9), squeeze=False)
    xs = [x for cv in curves.values() for x in cv["x"]]
    for ax, (k, ylabel) in zip(axes[0], metrics, strict=True):
        for lab, cv in curves.items():
            err = cv.get(f"{k}_err")
            ax.errorbar(cv["x"], cv[k], yerr=err, marker="o", ms=3, capsize=3 if err else 0, label=lab)
        if log_axis_if_decades(ax, [v for cv in curves.values() for v in cv[k]]):
            log_ticks(ax.yaxis)
        if log_x or (log_x is None and log_axis_if_decades(ax, xs, axis="x", ratio=100.0)):
            ax.set_xscale("log")
            log_ticks(ax.xaxis)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3, which="both")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    legend_right(axes[0, -1], handles, labels, title=err_label)
    fig.suptitle(title)
    return save(fig, path)
