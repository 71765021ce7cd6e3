# Fitted by `compactor calibrate` (targets mode) from config/targets/paper.yaml.
# Base configuration: config/paper.yaml; 152 evaluations, cost 0.06188 -> 0.0001733.
# Command: python benchmarks/bench_calibrate.py --out config/calibrated.yaml (2 seeds, 8 generations, 407 s).
# Result, in-sample: every fitted target within 1.6 % (2-D peak 2.69 -> 1.90 Hz, NSS 0.2384 m/s^2).
# Out of sample it FAILS: the fit meets the 2-D peak by a lightly damped passive seat (zeta 0.10) whose own
# resonance becomes the PSD maximum, so the held-out amplitudes go wrong: 3-D SPS a_rms 0.880 vs the implied
# 0.736 m/s^2 (+19.5 %; paper profile -15.7 %), 2-D 1.215 vs 0.814 (+49 %), Table 8 SPS 1.154 vs 0.621
# (+86 %), Table 6 maxima +140..+7600 %. The paper profile's 2-D peak (2.7 Hz) is the rear-frame bounce on the
# rigid-ground reading; no admissible seat value moves it without making the seat resonant. This file is
# shipped as that evidence (compactor reproduce shows it beside the default and the paper profile), not as a
# better machine: use config/paper.yaml for predictions. See docs/calibration.md. Values outside the fit are the base configuration's own.
# Fitted targets: sps_1d.psd_peak_hz, sps_2d.psd_peak_hz, sps_3d.psd_peak_hz, nss_3d.a_rms.
# Held-out targets (not fitted): sps_1d.psd_peak, sps_2d.psd_peak, sps_3d.psd_peak, sps_1d.a_rms, sps_2d.a_rms, sps_3d.a_rms, sps_3d.psd_peak_below_4hz.
# fitted-quantities: 1d/passive/psd_peak_hz, 2d/passive/psd_peak_hz, 3d/nss/a_rms, 3d/passive/psd_peak_hz
seat:
  friction:
    force: 19.534597810810915  # fitted from 20, range [0, 150], sd 0.607 N
  passive:
    c_s: 232.135583770204  # fitted from 700, range [100, 1500], sd 133 N s/m
    k_s: 16165.655281941357  # fitted from 15000, range [5000, 25000], sd 1.9e+03 N/m
vehicle:
  drum_isolator:
    lumping_1d: "single"  # from the base configuration
