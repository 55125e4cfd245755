# Issue 33 part 1, the SPH-only lever's validation stores (docs/generalisation.md, section 1,
# "Training with less drag"): as specs/drag-train.yaml on template 8, the validation template
# (1-7 train, 9-10 are the held-out test). No FEM data enters.
# Build: mech2ep dataset build --spec specs/drag-val.yaml --out data/drag-val --seed 71
n: 8
scar: false
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [8]
electrophysiology:
  protocols: [S1, S1S2]
mechanics:
  drag: [0.01, 0.3]
fixed:
  electrophysiology.max_restarts: 3
