# Leave-one-ionic-model-out test set (issue 33 part 2): the two left-out models, MS and BOCF,
# focal and reentry, on the held-out templates 9-10 (never in any training set), the spec's
# reentry defaults (docs/datasets.md). Built before any of the three LOMO models was scored.
# Index i gets (MS, S1), (MS, S1S2), (BOCF, S1), (BOCF, S1S2) in turn: 4 of each.
# Build: mech2ep dataset build --spec specs/lomo-test.yaml --out data/lomo-test --seed 60 --workers 2
n: 16
scar: false
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [9, 10]
electrophysiology:
  models: [MS, BOCF]
  protocols: [S1, S1S2]
fixed:
  electrophysiology.max_restarts: 3
