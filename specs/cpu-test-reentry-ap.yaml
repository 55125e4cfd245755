# The CPU recipe's test set for AP reentry (issue 18): templates 9-10, never seen in training,
# S1-S2 with the calibrated diffusivity and 40 mm S2 sites, as in specs/cpu-train-reentry-ap.yaml
# (without them AP reentry does not take at dp = 3 mm: docs/decisions.md "Reentry datasets").
# Build: mech2ep dataset build --spec specs/cpu-test-reentry-ap.yaml --out data/cpu-test-reentry-ap --seed 4
n: 4
scar: false
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [9, 10]
electrophysiology:
  models: [AP]
  protocols: [S1S2]
  # built before the spec named its calibrated models: as then, no model calibrated by the
  # spec and 20 mm S2 sites (today's defaults: AP and MS calibrated for S1S2, 40 mm)
  calibrate_cv: {}
  s2_radius: 20.0
fixed:
  electrophysiology.max_restarts: 3
  electrophysiology.calibrate_cv: true
  electrophysiology.s2_radius: 40.0
