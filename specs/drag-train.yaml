# Issue 33 part 1, the SPH-only lever (docs/generalisation.md, section 1, "Training with less
# drag"): paper Table 3 at dp = 3 mm, both protocols, all four models, templates 1-7 (8 is
# validation, 9-10 the held-out test), with the surroundings' drag c_d drawn log-uniformly in
# [0.01, 0.3] kPa·ms/mm² instead of the fixed 0.3: motion that is less local, as a quasi-static
# finite-element heart's is. No FEM data enters.
# Build: mech2ep dataset build --spec specs/drag-train.yaml --out data/drag-train --seed 70
n: 24
scar: false
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [1, 2, 3, 4, 5, 6, 7]
electrophysiology:
  protocols: [S1, S1S2]
mechanics:
  drag: [0.01, 0.3]
fixed:
  electrophysiology.max_restarts: 3
