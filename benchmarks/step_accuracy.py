"""Integrator step by measured accuracy: seat metrics at run.substeps = N against a 10x finer reference.

For each case (smooth base case, drum hop on stiff soil, seat end-stop impacts, the fused SAC+NSS loop) run
the same config + seed at several ``run.substeps`` (dt = run.dt_exchange / substeps) and at the reference
``10 x`` the current default (dt 1e-5 s), and print the relative error of the plain r.m.s. a_rms, the
ISO 2631-1 a_w and the PSD peak (frequency and value) of the seat acceleration. The result chooses the
default ``run.substeps`` in config/compactor.yaml (docs/model.md, integrator and exchange timing).

    .venv/bin/python benchmarks/step_accuracy.py [--duration 20] [--substeps 1,2,3,5,10] [--ref 100]
"""

from __future__ import annotations

import argparse
import time

from compactor_ros.config import load_config
from compactor_ros.errors import ConfigError
from compactor_ros.sim import simulate

_STIFF = 80e6 / (0.34 * 12.5e6)  # k_L = 80 MN/m with eps kept (the drum hops, docs/model.md drum on soil)
CASES = {
    "3d passive (base)": {"run.model": "3d", "run.seat": "passive"},
    "3d passive, drum hop": {"run.model": "3d", "run.seat": "passive", "soil.drum.k_es": 12.5e6 * _STIFF,
                             "soil.drum.k_ps": 6.44e6 * _STIFF},
    # Table 7's soft seat on the series wheel-ground reading (rear bounce on the seat's resonance): it hits
    "3d passive, end-stops": {"run.model": "3d", "run.seat": "passive", "seat.passive.k_s": 5800.0,
                              "seat.passive.c_s": 120.0, "seat.end_stop.clearance": 0.05,
                              "soil.wheel.contact": "series"},
    "3d sac+nss (fused)": {"run.model": "3d", "run.seat": "sac+nss"},
    "1d passive": {"run.model": "1d", "run.seat": "passive"},
}


def _metrics(cfg) -> tuple[dict[str, float], dict]:
    r = simulate(cfg)
    d = r.summary()
    return ({"a_rms": d["seat_a_rms"], "a_w": d["a_w"], "f_peak": d["psd_peak_hz"], "psd_peak": d["psd_peak"],
             "wall": r.wall_s}, d["plant"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--substeps", default="1,2,3,5,10")
    ap.add_argument("--ref", type=int, default=100)
    ap.add_argument("--config", default=None, help="base config file (default config/compactor.yaml)")
    ap.add_argument("--cases", default=None, help="';'-separated subset of case names (prefix match)")
    a = ap.parse_args()
    subs = [int(s) for s in a.substeps.split(",")]
    names = list(CASES) if a.cases is None else [n for n in CASES
                                                   if any(n.startswith(p) for p in a.cases.split(";"))]
    print(f"duration {a.duration} s + 5 s warm-up, seed 0, reference substeps {a.ref} (dt "
          f"{1e-3 / a.ref:.0e} s); errors relative to the reference [%], f_peak difference [Hz]")
    for name in names:
        base = {"run.duration_s": a.duration, "run.warmup_s": 5.0, "run.seed": 0, **CASES[name]}
        ref, st = _metrics(load_config(a.config, overrides={**base, "run.substeps": a.ref}))
        print(f"\n{name}: a_rms {ref['a_rms']:.4f} m/s2, a_w {ref['a_w']:.4f}, peak {ref['f_peak']:.2f} Hz / "
              f"{ref['psd_peak']:.4g}; drum contact lost {100 * st['drum_contact_lost_frac']:.1f} %, "
              f"end-stop hits {st['end_stop_hits']}")
        print("  substeps  dt[s]     a_rms%    a_w%   psd_peak%  df_peak  x-real-time")
        for n in subs:
            try:
                t0 = time.perf_counter()
                m, _ = _metrics(load_config(a.config, overrides={**base, "run.substeps": n}))
                wall = time.perf_counter() - t0
            except ConfigError as exc:  # a too-long step for the model: report it
                print(f"  {n:8d}  {1e-3 / n:.1e}  {type(exc).__name__}: {str(exc)[:70]}")
                continue
            err = {k: 100 * (m[k] - ref[k]) / ref[k] for k in ("a_rms", "a_w", "psd_peak")}
            print(f"  {n:8d}  {1e-3 / n:.1e}  {err['a_rms']:+8.3f} {err['a_w']:+8.3f} "
                  f"{err['psd_peak']:+9.3f}  {m['f_peak'] - ref['f_peak']:+6.2f}  "
                  f"{(a.duration + 5.0) / wall:8.0f}")


if __name__ == "__main__":
    main()
