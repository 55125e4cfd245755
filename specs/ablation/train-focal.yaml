# Ablations (issue 18.1), fixed training data, focal part: Table 3 at dp = 3 mm, S1, all four
# models, templates 1-7 (template 8 is the ablations' validation; 9-10 stay the test set).
# Build: mech2ep dataset build --spec specs/ablation/train-focal.yaml --out data/ablation/train-focal --seed 20
n: 8
scar: false
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [1, 2, 3, 4, 5, 6, 7]
electrophysiology:
  protocols: [S1]
