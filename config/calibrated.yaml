# Calibrated parameter set: a user config over config/compactor.yaml (use: --config config/calibrated.yaml).
# Produced by compactor_ros/study/calibrate.py (python -m compactor_ros.study.calibrate); docs/calibration.md.
#
# Target: the paper's passive-seat PSD peak FREQUENCY on the 2-D and 3-D models (Table 6: 1.899 Hz), within
# half a PSD bin (0.05 Hz), seed-averaged over terrain seeds 0-1. No amplitude (Table 6/8 PSD values, a_ws,
# percentages) is a target. Knobs in the calibration order (I_cy, n, k_s), each over its config range,
# earlier knobs preferred:
#
#   1. vehicle.inertia.cab_pitch (I_cy) 400-700 kg m^2: peak 1.5 Hz (2-D) / 1.5-1.6 Hz (3-D) at every value
#      (700 moves the 2-D peak down to 1.4 Hz). I_cy only moves the cab-pitch mode (2.09 -> 1.81 Hz), which
#      carries < 1 % seat energy. Not moved: stays 500.
#   2. soil.wheel.n (Bekker n) 0.5-1.1: the seat PSD peak follows the cab-floor peak, i.e. the rear-frame
#      bounce on tyres + Bekker soil (linear mode 1.53 Hz at n 0.7, 70 % z_rb energy). A smaller n stiffens
#      the Bekker tangent: n 0.5 -> 1.7 Hz in both models (mode 1.69 Hz); 0.6 -> 1.6; 0.8-1.1 -> 1.3-1.5 Hz.
#      Best value inside the range: 0.5 (the range end). Moved.
#   3. seat.k_s 5.8-15 kN/m (with n = 0.5): 1.6-1.7 Hz, never closer than n alone.
#   4. the production-seat fallback k_s 15 kN/m with c_s 600/700/800 N s/m (docs/model.md, passive seat; c_s is
#      tagged 'paper', the fallback offers it):
#      1.6 Hz in both models (interpolated peak 1.63 Hz vs 1.65-1.68 Hz without it): the stiffer seat
#      couples to the rear-frame bounce and pulls the floor peak down to 1.6 Hz. It does NOT bring the peak
#      nearer 1.9 Hz, so it is NOT used here (it would lower a_rms in 2-D and remove the end-stop hits, but
#      adopting it for that would be an amplitude calibration).
#
# Result: 1.9 Hz is NOT reachable with the admissible knobs; the nearest is 1.7 Hz (objective 0.2 Hz, down
# from 0.4 Hz). The 1-D peak (2.6 Hz, the vehicle mode; Table 6: 2.299 Hz) has none of these knobs (k_s
# does not move the vehicle mode: 2.60 -> 2.62 Hz). See the h8 report for the full numbers.
soil:
  wheel:
    n: 0.5  # soil.wheel.n from 0.7 to 0.5 (range 0.5-1.1): 2-D/3-D passive-seat PSD peak 1.5 -> 1.7 Hz
