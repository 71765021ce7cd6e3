# The paper's machine as best read: plain value overrides of config/compactor.yaml (use: --config config/paper.yaml).
# Each entry is a reading of the paper or an estimate for the real machine, justified by physics or a source,
# never chosen to match a result: the paper's results (Tables 6, 8, Figs 8, 11, 12, the 9.6 % of section 4.3)
# are comparison targets only (config/targets/paper.yaml, compactor reproduce / calibrate).
# Where the default (config/compactor.yaml) already holds the same reading it is restated here, so this
# profile does not move when a default changes. Background: docs/model.md (wheel-ground, passive seat,
# seat friction, models and lumping).

soil:
  wheel:
    # The paper prints no F_w law. Fig 1 and the symbol list put the wheel's k_w, c_w directly on the road
    # excitation q_w, and on a single-drum roller the rear tyres run in the lane the drum has just compacted
    # (k_L = 4.25 MN/m under the drum vs 0.5 MN/m per tyre): tyre on rigid ground. Table 5's loose-soil
    # Bekker values under the wheel then enter only traction, which the vertical model does not have.
    contact: rigid

seat:
  passive:
    # The passive seat (SPS, Fig 5/8a) is a production suspension seat; the paper gives it no numbers of its
    # own. Table 7's k_s 5.8 kN/m, c_s 120 N s/m belong to the NSS seat and give zeta 0.085 (x6 at
    # resonance), far below production seats (resonance transmissibility about 1.5-2, zeta 0.25-0.4).
    # Estimate: 15 kN/m and 700 N s/m (2.11 Hz, zeta 0.31 with 85 kg).
    k_s: 15000.0
    c_s: 700.0
  friction:
    # The paper neglects friction in the NSS joints (its assumption 3); the measured machine has it.
    # Order of magnitude: the four guide-bar pins carry the horizontal springs' preload, k_n (b - (a - c)) =
    # 3654 N/m x 0.137 m = 500 N each (derived, Table 7); mu 0.1 on 6 mm pins over the 0.178 m bar gives
    # 4 x 0.1 x 500 x 0.006 / 0.178 = 7 N at the seat, plus the vertical guide and the damper seals (of the
    # same order): 10-50 N. 20 N is the geometric middle of that band, applied to every seat variant.
    force: 20.0

vehicle:
  drum_isolator:
    # Eq 7 read literally: the 1-D (and 2-D) isolator force is k_d (z_b - z_d) + c_d (...) with the single
    # k_d, c_d of Table 4 (the 3-D model writes k_dj per isolator). The default 'sum' is the exact lumping of
    # the parallel pair; the paper's 1-D model, as printed, uses one.
    lumping_1d: single
