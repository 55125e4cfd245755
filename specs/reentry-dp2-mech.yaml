# Issue 14.3's subset at the paper's dp = 2 mm with mechanics: S1-S2 draws of the four models
# (balanced) with the spec's defaults for calibration and S2 size as they were when it was
# built (17th session: FK raw at every spacing; stated below, so that it rebuilds as built),
# at most 3 restarts. Since then the default at dp 2 calibrates FK to 25 % of the continuum
# speed: specs/reentry-dp2-mech-fk-bocf.yaml.
# Build: mech2ep dataset build --spec specs/reentry-dp2-mech.yaml --out data/reentry-dp2-mech --seed 42 --workers 2
n: 8
dp: 2.0
electrophysiology:
  protocols: [S1S2]
  calibrate_cv: {S1: {}, S1S2: {AP: 1.0, MS: 1.0, BOCF: 0.35}}
fixed:
  electrophysiology.max_restarts: 3
