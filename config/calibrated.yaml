# Fitted by `compactor calibrate` (targets mode) from config/targets/paper.yaml.
# Base configuration: config/paper.yaml; 84 evaluations, cost 0.0632 -> 0.06303.
# Command: python benchmarks/bench_calibrate.py --seeds 1 --maxiter 5 --popsize 4 --out config/calibrated.yaml
# Result: the seat parameters cannot move the 2-D peak (2.70 Hz fitted vs Table 6's 1.899 Hz: it is the
# rear-frame bounce on the rigid-ground reading, not the seat), so that target stays 42 % off; c_s is not
# identifiable from these targets (s.d. 9.8e3 N s/m, larger than its range); the friction force (19.5 N)
# is what matches the measured NSS seat (0.2382 vs 0.2385 m/s^2). Held-out: 3-D SPS a_rms 0.598 vs the
# implied 0.736 m/s^2 (-18.8 %), 2-D 0.733 vs 0.814 (-9.9 %), Table 8 SPS 0.536 vs 0.621 (-13.6 %).
# See docs/calibration.md. Values outside the fit are the base configuration's own.
# Fitted targets: sps_1d.psd_peak_hz, sps_2d.psd_peak_hz, sps_3d.psd_peak_hz, nss_3d.a_rms.
# Held-out targets (not fitted): sps_1d.psd_peak, sps_2d.psd_peak, sps_3d.psd_peak, sps_1d.a_rms, sps_2d.a_rms, sps_3d.a_rms, sps_3d.psd_peak_below_4hz.
# fitted-quantities: 1d/passive/psd_peak_hz, 2d/passive/psd_peak_hz, 3d/nss/a_rms, 3d/passive/psd_peak_hz
seat:
  friction:
    force: 19.519996197425687  # fitted from 20, range [0, 150], sd 0.601 N
  passive:
    c_s: 1174.3153259629455  # fitted from 700, range [100, 1500], sd 9.8e+03 N s/m
    k_s: 16974.276657573173  # fitted from 15000, range [5000, 25000], sd 28.4 N/m
vehicle:
  drum_isolator:
    lumping_1d: "single"  # from the base configuration
