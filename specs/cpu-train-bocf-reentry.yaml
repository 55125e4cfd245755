# The CPU training recipe (issue 18), BOCF reentry with the spec's defaults (35 % of the
# continuum speed, 40 mm S2 sites) in dp = 3 mm hearts with mechanics, templates 1-8 (template 8
# goes to validation): the worst test category of cpu-tiny-7 (0.149, 0.48x the mean predictor)
# had two training simulations.
# Build: mech2ep dataset build --spec specs/cpu-train-bocf-reentry.yaml --out data/cpu-train-bocf-reentry --seed 18 --workers 2
n: 6
scar: false
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [1, 2, 3, 4, 5, 6, 7, 8]
electrophysiology:
  models: [BOCF]
  protocols: [S1S2]
fixed:
  electrophysiology.max_restarts: 3
