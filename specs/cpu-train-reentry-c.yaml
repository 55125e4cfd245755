# The CPU training recipe (issue 18), reentry with the spec's defaults: S1-S2 draws of all four
# models, balanced, in dp = 3 mm hearts with mechanics, templates 1-8 (template 8 goes to
# validation). The earlier reentry sets predate the calibrated defaults (AP and MS at the
# continuum speed, BOCF at 35 % of it, 40 mm S2 sites) and hold no BOCF reentry at all; this set
# is what `dataset build` gives a user today.
# Build: mech2ep dataset build --spec specs/cpu-train-reentry-c.yaml --out data/cpu-train-reentry-c --seed 16 --workers 2
n: 16
scar: false
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [1, 2, 3, 4, 5, 6, 7, 8]
electrophysiology:
  protocols: [S1S2]
fixed:
  electrophysiology.max_restarts: 3
