# Calibration targets from the paper's reported results (Jiang et al., IJAV 2023), for `compactor calibrate
# --targets config/targets/paper.yaml` only: no model code reads this file (docs/calibration.md).
#
# Fitted (weight > 0): Table 6's PSD peak FREQUENCIES of the passive seat (SPS) on the 1-D, 2-D and 3-D
# models, which locate the modes and depend on no excitation amplitude, and the one MEASURED number of the
# paper, the NSS seat's a_ws = 0.2385 m/s^2 on the real machine (section 4.3, Fig 10a), compared with our
# plain r.m.s. a_rms (the paper's eq 23) of the 3-D NSS case. A weight w is read as the inverse variance
# w / (2 %)^2 of the log ratio fitted/target (docs/calibration.md).
#
# Held out (weight 0: computed before and after the fit, never fitted), i.e. the out-of-sample check:
# - Table 6's maximum PSD values: amplitudes of a table that contradicts Table 8 (Table 8 prints 0.621
#   m^2 s^-3 below 4 Hz for the same 3-D passive case whose whole-band maximum Table 6 prints as 0.480,
#   although the Table 6 peak lies at 1.9 Hz, below 4 Hz), and that scale with the unknown road amplitude
#   squared;
# - the a_ws IMPLIED by the paper's percentages for the passive seat (Fig 8c with the section 4.3
#   simulation and Fig 11b: SPS = 0.2157 / (1 - 0.707) = 0.736 m/s^2, 1-D = SPS / (1 - 0.359),
#   2-D = SPS / (1 - 0.096));
# - Table 8's SPS maximum PSD below 4 Hz.
# `compactor reproduce` reports the remaining claims (Table 8, Fig 11b, Fig 12) out of sample too.
source: "Jiang et al., IJAV 2023: Table 6 peak frequencies, section 4.3 (fitted); Table 6 maxima, Fig 8c/11b implied a_ws, Table 8 SPS (held out)"
seeds: 2
overrides: {}
cases:
  sps_1d: {model: 1d, seat: passive}
  sps_2d: {model: 2d, seat: passive}
  sps_3d: {model: 3d, seat: passive}
  nss_3d: {model: 3d, seat: nss}
targets:
  - {case: sps_1d, metric: psd_peak_hz, value: 2.299, weight: 1.0, source: "Table 6"}
  - {case: sps_2d, metric: psd_peak_hz, value: 1.899, weight: 1.0, source: "Table 6"}
  - {case: sps_3d, metric: psd_peak_hz, value: 1.899, weight: 1.0, source: "Table 6"}
  - {case: sps_1d, metric: psd_peak, value: 1.157, weight: 0.0, source: "Table 6"}
  - {case: sps_2d, metric: psd_peak, value: 0.598, weight: 0.0, source: "Table 6"}
  - {case: sps_3d, metric: psd_peak, value: 0.480, weight: 0.0, source: "Table 6"}
  - {case: nss_3d, metric: a_rms, value: 0.2385, weight: 1.0, source: "section 4.3, Fig 10a (measured)"}
  - {case: sps_1d, metric: a_rms, value: 1.148, weight: 0.0, source: "Fig 8c + 4.3 + Fig 11b (implied)"}
  - {case: sps_2d, metric: a_rms, value: 0.814, weight: 0.0, source: "Fig 8c + 4.3 + Fig 11b (implied)"}
  - {case: sps_3d, metric: a_rms, value: 0.736, weight: 0.0, source: "Fig 8c + 4.3 + Fig 11b (implied)"}
  - {case: sps_3d, metric: psd_peak_below_4hz, value: 0.621, weight: 0.0, source: "Table 8"}
