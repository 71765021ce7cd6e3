"""Generic matplotlib PNG plots (Agg backend) for analyze, sweep and reproduce.

Every function takes plain arrays, writes one PNG and returns its path; labels carry units, titles name the
record. Nothing here computes a metric.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

__all__ = ["plot_metric_lines", "psd_overlay", "running_rms_plot", "save", "time_history"]

_DPI = 120
_SIZE = (9.0, 4.8)


def save(fig: plt.Figure, path: str | Path) -> Path:
    """Write ``fig`` as PNG (parent directory created) and close it."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(p, dpi=_DPI)
    plt.close(fig)
    return p


def time_history(path: str | Path, t: np.ndarray, series: Mapping[str, np.ndarray], *, title: str,
                 ylabel: str = "acceleration [m/s²]", xlabel: str = "time [s]",
                 note: str | None = None, stacked: bool = False,
                 spans: Sequence[tuple[float, float]] = (), span_label: str = "gap") -> Path:
    """Line plot of one or more signals against time.

    Parameters
    ----------
    path
        Output PNG.
    t
        Time [s], shared by all series (or a mapping entry may be a (t, y) pair).
    series
        ``{label: y}`` or ``{label: (t, y)}``.
    stacked
        One panel per series (shared time axis) instead of overlaying them.
    spans
        (start [s], length [s]) intervals to shade, e.g. gaps in the recording.
    """
    n = len(series) if stacked else 1
    fig, axes = plt.subplots(n, 1, figsize=(_SIZE[0], _SIZE[1] if n == 1 else 2.6 * n + 0.6),
                             sharex=True, squeeze=False)
    for k, (label, y) in enumerate(series.items()):
        ax = axes[k if stacked else 0, 0]
        tt, yy = (y[0], y[1]) if isinstance(y, tuple) else (t, y)
        ax.plot(tt, yy, lw=0.6, label=label, color=f"C{k}")
    for row in axes[:, 0]:
        for m, (a, b) in enumerate(spans):
            row.axvspan(a, a + b, color="C3", alpha=0.2, label=span_label if m == 0 else None)
        row.set_ylabel(ylabel)
        row.grid(True, alpha=0.3)
        if len(series) > 1 or note or spans:
            row.legend(loc="upper right", title=note, fontsize=8, title_fontsize=8)
    axes[-1, 0].set_xlabel(xlabel)
    axes[0, 0].set_title(title)
    return save(fig, path)


def psd_overlay(path: str | Path, curves: Mapping[str, tuple[np.ndarray, np.ndarray]], *, title: str,
                f_max: float = 10.0, mark_hz: float | None = 4.0, note: str | None = None,
                ylabel: str = "PSD [m² s⁻³]") -> Path:
    """Overlay of PSDs on a log y axis from 0 to ``f_max`` [Hz], with a vertical line at ``mark_hz``.

    ``curves`` maps a label to (f [Hz], G); ``note`` (e.g. window, Δf, averages, raw/weighted) goes into
    the legend title.
    """
    fig, ax = plt.subplots(figsize=_SIZE)
    top = 0.0
    for label, (f, g) in curves.items():
        m = (f > 0) & (f <= f_max)
        if np.any(m):
            top = max(top, float(np.max(g[m])))
        ax.semilogy(f[m], np.maximum(g[m], 1e-30), lw=1.0, label=label)
    if top > 0:
        ax.set_ylim(bottom=top * 1e-8, top=top * 3.0)  # eight decades: readable, not 1e-30 leakage floors
    if mark_hz is not None:
        ax.axvline(mark_hz, color="k", ls="--", lw=0.8, label=f"{mark_hz:g} Hz")
    ax.set_xlim(0.0, f_max)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper right", fontsize=8, title=note, title_fontsize=7)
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
    ax.set_xlabel("time [s]")
    ax.set_ylabel("weighted acceleration [m/s²]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    return save(fig, path)


def plot_metric_lines(path: str | Path, curves: Mapping[str, Mapping[str, Any]], xlabel: str, title: str,
                      metrics: Sequence[tuple[str, str]] = (("a_w", "a_w, Wk-weighted (m/s²)"),
                                                            ("a_rms", "a_rms, eq 23 (m/s²)"))) -> Path:
    """Side-by-side panels of metric vs parameter, one line per curve, optional seed error bars.

    ``curves[label]`` holds ``x`` and, per metric, a list of means; ``<metric>_std`` (optional) gives
    error bars over seeds (as in the paper's Fig 12, which shows one realisation).
    """
    fig, axes = plt.subplots(1, len(metrics), figsize=(5 * len(metrics), 3.6), squeeze=False)
    for ax, (k, ylabel) in zip(axes[0], metrics, strict=True):
        for lab, cv in curves.items():
            err = cv.get(f"{k}_std")
            ax.errorbar(cv["x"], cv[k], yerr=err, marker="o", ms=3, capsize=2 if err else 0, label=lab)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    return save(fig, path)
