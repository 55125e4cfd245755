# The CPU training recipe (issue 18), scarred focal beats: S1 with a scar, all four models,
# templates 1-8 (scarred focal was the third run's weakest focal category, 0.095-0.117 on test).
# Build: mech2ep dataset build --spec specs/cpu-train-focal-scar.yaml --out data/cpu-train-focal-scar --seed 15
n: 8
scar: true
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [1, 2, 3, 4, 5, 6, 7, 8]
electrophysiology:
  protocols: [S1]
