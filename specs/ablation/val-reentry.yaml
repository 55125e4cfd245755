# Ablations (issue 18.1), validation, reentrant part: template 8 only, S1-S2, MS and FK.
# Build: mech2ep dataset build --spec specs/ablation/val-reentry.yaml --out data/ablation/val-reentry --seed 23
n: 2
scar: false
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [8]
electrophysiology:
  models: [MS, FK]
  protocols: [S1S2]
  # built before the spec named its calibrated models: as then, no model calibrated by the
  # spec and 20 mm S2 sites (today's defaults: AP and MS calibrated for S1S2, 40 mm)
  calibrate_cv: {}
  s2_radius: 20.0
fixed:
  electrophysiology.max_restarts: 3
