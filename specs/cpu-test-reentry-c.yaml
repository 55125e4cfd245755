# The CPU test set (issue 18), reentry with the spec's defaults: one S1-S2 draw of each of the
# four models (AP and MS at the continuum speed, BOCF at 35 % of it, FK raw, 40 mm S2 sites) in
# dp = 3 mm hearts with mechanics, on the held-out templates 9-10. The first test of BOCF
# reentry; built after the seventh run's rule was fixed and scored once, after its choice.
# Build: mech2ep dataset build --spec specs/cpu-test-reentry-c.yaml --out data/cpu-test-reentry-c --seed 17 --workers 2
n: 4
scar: false
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [9, 10]
electrophysiology:
  protocols: [S1S2]
fixed:
  electrophysiology.max_restarts: 3
