# The CPU training recipe (issue 18), scarred reentry: S1-S2 with a scar for the models whose
# reentry takes in dp = 3 mm hearts without calibration (MS, FK), templates 1-8. The third run's
# test scored FK and MS reentry worst (0.45-0.60x the mean predictor) and its fine-tuning data
# held no scar at all; this set adds both.
# Build: mech2ep dataset build --spec specs/cpu-train-reentry-scar.yaml --out data/cpu-train-reentry-scar --seed 14
n: 8
scar: true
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
