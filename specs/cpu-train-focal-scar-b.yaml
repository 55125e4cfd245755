# The CPU training recipe (issue 18), scarred focal beats of BOCF and MS in dp = 3 mm hearts with
# mechanics, templates 1-8 (template 8 goes to validation): cpu-tiny-7's open focal goals are
# BOCF focal with scar (0.099, goal 0.08) and MS focal activation maps (r 0.89, goal 0.9);
# the training set holds 3 scarred focal simulations of each model.
# Build: mech2ep dataset build --spec specs/cpu-train-focal-scar-b.yaml --out data/cpu-train-focal-scar-b --seed 19 --workers 2
n: 8
scar: true
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [1, 2, 3, 4, 5, 6, 7, 8]
electrophysiology:
  models: [BOCF, MS]
  protocols: [S1]
