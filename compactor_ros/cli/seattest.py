"""``compactor seattest``: the ISO 7096 laboratory test of a seat on the simulated rig (SEAT, damping test).

Example::

    compactor seattest --class EM5 --seat passive --seat-limit 1.0 --damping-limit 2.0 --plot out/
    compactor seattest --class EM5 --config my_seat.yaml --classes limits.yaml --json   # a calibrated seat

The numerics are :mod:`compactor_ros.study.seattest` and :mod:`compactor_ros.model.seat_input`
(docs/seattest.md). Module level imports no numerics.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from compactor_ros.catalogue import SEATS
from compactor_ros.cli._args import add_config_args, check_output_path, load_cli_config
from compactor_ros.errors import ConfigError

__all__ = ["add_parser", "main"]


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Register ``compactor seattest``."""
    p = subparsers.add_parser(
        "seattest", help="ISO 7096 laboratory seat test on the simulated rig: SEAT and damping test",
        description="The laboratory test of an earth-moving machine seat (ISO 7096, after ISO 10326-1) on "
                    "the simulated rig: the platform driven by an input spectral class (EM1-EM9 of EN ISO "
                    "7096:2000, or a class of your own), repeated trials per test person, the SEAT factor "
                    "(a_w seat / a_w platform, W_k) against the class limit, and the damping test (the "
                    "transmissibility at the seat's resonance, sine dwells) against its limit; pass/fail "
                    "with the numbers. ISO 7096's class-to-machine table and its limits were not found in "
                    "the sources of this product: give the limits (--seat-limit, --damping-limit, or "
                    "--classes FILE), else the verdict reads 'not evaluated: TEST_LIMIT_MISSING'. Any seat "
                    "of the product (--seat), or a seat identified from a bag or CSV: --config the YAML that "
                    "'compactor calibrate --bag/--csv ... --out FILE' wrote. docs/seattest.md.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n"
               "  compactor seattest --class EM5 --seat passive --seat-limit 1.0 --damping-limit 2.0\n"
               "  compactor seattest --class EM5 --seat nss --mass 55 --mass 98 --plot out/\n"
               "  compactor seattest --class SOIL --classes my_classes.yaml --config identified_seat.yaml\n"
               "  compactor seattest --list-classes")
    p.add_argument("--class", dest="cls", metavar="NAME",
                   help="input spectral class: EM1-EM9 (built in), or a class of --classes FILE")
    p.add_argument("--classes", metavar="FILE",
                   help="YAML of classes and limits (built-in class names get limits; new names a PSD: "
                        "highpass/lowpass [order, Hz], a_rms, band_hz, or a psd table)")
    p.add_argument("--list-classes", action="store_true", help="print the available classes and exit")
    p.add_argument("--seat", choices=SEATS, help="seat suspension (run.seat)")
    p.add_argument("--mass", dest="masses", type=float, action="append", metavar="KG",
                   help="test person: seat + driver mass [kg] (repeatable; default seat.mass)")
    p.add_argument("--repeats", type=int, default=None, metavar="N",
                   help="trials per test person (default 3, ISO 10326-1)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="recorded duration of each trial [s] (default 120)")
    p.add_argument("--warmup", type=float, default=None, metavar="S", help="warm-up of each trial [s] "
                   "(default 10)")
    p.add_argument("--seed", type=int, default=None, metavar="N",
                   help="seed of the first trial's input realisation (trial r uses seed + r; default 0)")
    p.add_argument("--seat-limit", type=float, metavar="RATIO",
                   help="SEAT limit of the class as a ratio (e.g. 0.9 = 90 %%), over a --classes value")
    p.add_argument("--damping-limit", type=float, metavar="T",
                   help="limit of the transmissibility at resonance, over a --classes value")
    p.add_argument("--damping-amplitude", type=float, metavar="M",
                   help="damping test: platform displacement amplitude [m] (default 0.01)")
    p.add_argument("--damping-band", type=float, nargs=2, metavar=("LO", "HI"),
                   help="damping test: frequency band of the dwells [Hz] (default 0.2 10)")
    add_config_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the report")
    p.add_argument("--plot", metavar="DIR", help="write DIR/seattest.<format>: input PSD vs target, damping "
                   "test")
    p.add_argument("--strict", action="store_true", help="exit 5 on any finding (docs/validity.md)")
    p.set_defaults(func=main)
    return p


def _list_classes() -> str:
    from compactor_ros.model.seat_input import CLASS_SOURCE, CLASSES

    lines = [f"built-in input spectral classes ({CLASS_SOURCE}):",
             "  class  high-pass     low-pass      r.m.s. [m/s^2] in band [Hz]   "
             "PSD peak [(m/s^2)^2/Hz] at [Hz]"]
    for c in CLASSES.values():
        d = c.describe()
        lines.append(f"  {c.name:<5}  {c.highpass[0]}-pole {c.highpass[1]:<4g}  {c.lowpass[0]}-pole "
                     f"{c.lowpass[1]:<4g}   {c.band_rms:5.2f} in {c.band_hz[0]:g}-{c.band_hz[1]:g}"
                     f"          {d['psd_peak']:.3f} at {d['psd_peak_hz']:.2f}")
    lines += ["  Which machine family each class stands for (soil compactors are one of ISO 7096's families)",
              "  and the SEAT and damping limits were not found in the sources of this product: take them",
              "  from your copy of the standard (docs/seattest.md)."]
    return "\n".join(lines)


def _human(r: dict[str, Any]) -> str:
    c = r["class"]
    t = r["test"]
    if "highpass" in c:
        shape = (f"{c['highpass']['order']}-pole high-pass {c['highpass']['f_hz']:g} Hz x "
                 f"{c['lowpass']['order']}-pole low-pass {c['lowpass']['f_hz']:g} Hz")
    else:
        shape = f"PSD table of {len(c['table'])} points"
    chk = [x["input_check"] for x in r["runs"]]
    dev = max(x["max_dev"] for x in chk)
    err = max((x["rms_error_pct"] for x in chk), key=abs)
    lines = [f"compactor seattest: seat {r['seat']} on class {c['name']} ({c['source']})",
             f"  input   {shape}: {c['a_rms']:.3g} m/s^2 r.m.s. in {c['band_hz'][0]:g}-{c['band_hz'][1]:g} "
             f"Hz, PSD peak {c['psd_peak']:.3g} (m/s^2)^2/Hz at {c['psd_peak_hz']:.2f} Hz",
             f"          generated ({len(chk)} trials): r.m.s. {err:+.3f} % of the class, 1/3-octave PSD "
             f"within {100 * dev:.2f} % of the peak (tolerance {100 * c['tolerance_frac_of_peak']:g} %)"]
    if c.get("source_scale_vs_rms_pct") is not None and abs(c["source_scale_vs_rms_pct"]) > 2.0:
        lines.append(f"          note: the source's PSD scale {c['psd_scale_source']:g} and its r.m.s. "
                     f"differ by {c['source_scale_vs_rms_pct']:+.1f} % in PSD; the input follows the r.m.s.")
    lines.append(f"  SEAT test  {t['repeats']} trial(s) x {t['duration_s']:g} s (+{t['warmup_s']:g} s "
                 f"warm-up) per test person, seeds {t['seed']}..{t['seed'] + t['repeats'] - 1}")
    for pp in r["persons"]:
        runs = pp["seat_ratio_runs"]
        lines.append(f"    {pp['mass_kg']:g} kg: a_w seat {pp['a_w_seat']:.4f}, platform "
                     f"{pp['a_w_floor']:.4f} m/s^2 -> SEAT {100 * pp['seat_ratio']:.1f} % (trials "
                     f"{100 * min(runs):.1f}-{100 * max(runs):.1f} %), end-stop hits {pp['end_stop_hits']}")
    s = r["seat_test"]
    lim = "-" if s["limit"] is None else f"{s['limit']:g} ({100 * s['limit']:g} %)"
    lines.append(f"    SEAT {s['seat_ratio']:.3f} (worst test person) against limit {lim}: {s['verdict']}")
    d = r["damping_test"]
    st = d["per_mass"][0]["settings"]
    lines.append(f"  damping test  sine dwells of ±{1000 * st['amplitude_m']:g} mm platform displacement, "
                 f"{st['f_lo_hz']:g}-{st['f_hi_hz']:g} Hz ({st['points']} + {st['refine']} frequencies)")
    for pm in d["per_mass"]:
        lines.append(f"    {pm['mass_kg']:g} kg: resonance {pm['resonance_hz']:.3f} Hz, transmissibility "
                     f"{pm['transmissibility']:.3f}")
    lim = "-" if d["limit"] is None else f"{d['limit']:g}"
    lines.append(f"    T at resonance {d['transmissibility']:.3f} against limit {lim}: {d['verdict']}")
    src = {x for x in (s["limit_source"], d["limit_source"]) if x}
    if src:
        lines.append(f"  limits from: {'; '.join(sorted(src))}")
    lines.append(f"  verdict  {r['verdict']}")
    for n in r["notes"]:
        lines.append(f"  note: {n}")
    from compactor_ros.validity import findings_lines

    lines += findings_lines(r["warnings"])
    return "\n".join(lines)


def _check_positive(v: float | None, opt: str) -> None:
    if v is not None and not (math.isfinite(v) and v > 0):
        raise ConfigError(f"{opt}: must be > 0, got {v:g}")


def main(args: argparse.Namespace) -> int:
    """Entry of ``compactor seattest``; returns the exit code."""
    if args.list_classes:
        print(_list_classes())
        return 0
    if not args.cls:
        raise ConfigError("--class: give the input spectral class (EM1-EM9 or one of --classes FILE; "
                          "--list-classes lists them)")
    for v, opt in ((args.seat_limit, "--seat-limit"), (args.damping_limit, "--damping-limit"),
                   (args.damping_amplitude, "--damping-amplitude"), (args.duration, "--duration")):
        _check_positive(v, opt)
    from compactor_ros.study.seattest import check_limit

    check_limit(args.seat_limit, "seat", "--seat-limit")
    check_limit(args.damping_limit, "damping", "--damping-limit")
    if args.plot:
        check_output_path(args.plot, "--plot", directory=True)
    from compactor_ros.study.seattest import (
        DAMPING,
        DEFAULTS,
        Limits,
        load_class_file,
        resolve_class,
        run_seat_test,
    )
    from compactor_ros.validity import exit_code, findings_from

    user_cls, user_lim = load_class_file(args.classes) if args.classes else ({}, {})
    cls = resolve_class(args.cls, user_cls)
    lim = user_lim.get(cls.name, Limits())
    if args.seat_limit is not None or args.damping_limit is not None:
        from_file = ((args.seat_limit is None and lim.seat is not None)
                     or (args.damping_limit is None and lim.damping is not None))
        lim = Limits(args.seat_limit if args.seat_limit is not None else lim.seat,
                     args.damping_limit if args.damping_limit is not None else lim.damping,
                     "; ".join([*([lim.source] if from_file and lim.source else []), "command line"]))
    cfg = load_cli_config(args, {"run.seat": args.seat} if args.seat else None)
    damping = dict(DAMPING)
    if args.damping_amplitude is not None:
        damping["amplitude_m"] = float(args.damping_amplitude)
    if args.damping_band is not None:
        damping["f_lo_hz"], damping["f_hi_hz"] = (float(x) for x in args.damping_band)
    warm = DEFAULTS["warmup_s"] if args.warmup is None else float(args.warmup)
    if not (math.isfinite(warm) and warm >= 0):
        raise ConfigError(f"--warmup: must be >= 0 s, got {warm:g}")
    rep = run_seat_test(cfg, cls, lim, masses=args.masses,
                        repeats=DEFAULTS["repeats"] if args.repeats is None else int(args.repeats),
                        duration_s=DEFAULTS["duration_s"] if args.duration is None else float(args.duration),
                        warmup_s=warm, seed=DEFAULTS["seed"] if args.seed is None else int(args.seed),
                        damping=damping, keep_arrays=bool(args.plot))
    arrays = rep.pop("_arrays", None)
    if args.plot and arrays is not None:
        from compactor_ros.plots.seattest import seattest_figure

        try:
            rep["plots"] = {"seattest": str(seattest_figure(args.plot, rep, arrays))}
        except OSError as exc:
            raise ConfigError(f"--plot {args.plot}: cannot write ({exc.strerror})") from None
    if args.json:
        from compactor_ros.jsonutil import json_safe

        print(json.dumps(json_safe(rep), sort_keys=True, allow_nan=False))
    else:
        print(_human(rep))
        if rep.get("plots"):
            print(f"  plot     {rep['plots']['seattest']}")
    return exit_code(findings_from(rep["warnings"]), args.strict)
