# Issue 14.3's subset at the paper's dp = 2 mm with mechanics: S1-S2 draws of the four models
# (balanced) with the spec's defaults for calibration and S2 size, at most 3 restarts.
# Build: mech2ep dataset build --spec specs/reentry-dp2-mech.yaml --out data/reentry-dp2-mech --seed 42 --workers 2
n: 8
dp: 2.0
electrophysiology:
  protocols: [S1S2]
fixed:
  electrophysiology.max_restarts: 3
