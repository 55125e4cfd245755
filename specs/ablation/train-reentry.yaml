# Ablations (issue 18.1), fixed training data, reentrant part: S1-S2 for MS and FK (the models
# whose raw reentry takes at dp = 3 mm, issue 14), at most 3 restarts, templates 1-7.
# Build: mech2ep dataset build --spec specs/ablation/train-reentry.yaml --out data/ablation/train-reentry --seed 21
n: 3
scar: false
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [1, 2, 3, 4, 5, 6, 7]
electrophysiology:
  models: [MS, FK]
  protocols: [S1S2]
  # built before the spec named its calibrated models: as then, no model calibrated by the
  # spec and 20 mm S2 sites (today's defaults: AP and MS calibrated for S1S2, 40 mm)
  calibrate_cv: {}
  s2_radius: 20.0
fixed:
  electrophysiology.max_restarts: 3
