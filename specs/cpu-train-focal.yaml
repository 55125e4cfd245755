# The CPU training recipe (issue 18), focal part: paper Table 3 at dp = 3 mm, S1 only,
# all four models, templates 1-8 (templates 9-10 are the held-out test set, specs/cpu-test.yaml).
# Build: mech2ep dataset build --spec specs/cpu-train-focal.yaml --out data/cpu-train-focal --seed 10
n: 16
scar: false
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [1, 2, 3, 4, 5, 6, 7, 8]
electrophysiology:
  protocols: [S1]
