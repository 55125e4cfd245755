# The CPU training recipe (issue 18): paper Table 3 at dp = 3 mm, the paper's durations.
# test set, with scars; templates [9, 10] (never seen in training).
# Build: mech2ep dataset build --spec specs/cpu-test-scar.yaml --out data/cpu-test-scar --seed SEED
n: 8
scar: true
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [9, 10]
electrophysiology:
  # built before the spec named its calibrated models: as then, no model calibrated by the
  # spec and 20 mm S2 sites (today's defaults: AP and MS calibrated for S1S2, 40 mm)
  calibrate_cv: {}
  s2_radius: 20.0
fixed:
  # AP and BOCF S1-S2 do not take at dp = 3 mm (issue 14): give up after 3 attempts
  electrophysiology.max_restarts: 2
