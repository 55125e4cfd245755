# Ablations (issue 18.1), validation, focal part: template 8 only (never trained on), S1.
# Build: mech2ep dataset build --spec specs/ablation/val.yaml --out data/ablation/val --seed 22
n: 4
scar: false
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [8]
electrophysiology:
  protocols: [S1]
