# The CPU training recipe (issue 18), AP reentry: S1-S2 in dp = 3 mm hearts takes only with the
# calibrated diffusivity and 40 mm S2 sites (10 of 10 draws alive at 3,900 ms against 0 of 10
# raw; docs/decisions.md "Reentry datasets"), at most 3 restarts, templates 1-8.
# Build: mech2ep dataset build --spec specs/cpu-train-reentry-ap.yaml --out data/cpu-train-reentry-ap --seed 12
n: 8
scar: false
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [1, 2, 3, 4, 5, 6, 7, 8]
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
