# The CPU training recipe (issue 18), reentrant part: S1-S2 for the models whose reentry takes
# in dp = 3 mm hearts (MS, FK; AP and BOCF failed 21 attempts each in the test set, issue 14),
# at most 3 restarts, templates 1-8 (n 4 in the first run, 12 in the second, 24 in the third;
# the same seed extends it: raising n only simulates the new indices).
# Build: mech2ep dataset build --spec specs/cpu-train-reentry.yaml --out data/cpu-train-reentry --seed 11
n: 24
scar: false
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [1, 2, 3, 4, 5, 6, 7, 8]
electrophysiology:
  models: [MS, FK]
  protocols: [S1S2]
  # built before the spec named its calibrated models: as then, no model calibrated by the
  # spec and 20 mm S2 sites (today's defaults: AP and MS calibrated for S1S2, 40 mm)
  calibrate_cv: {}
  s2_radius: 20.0
fixed:
  electrophysiology.max_restarts: 3
