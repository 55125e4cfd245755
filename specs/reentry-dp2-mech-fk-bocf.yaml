# Issue 14.3 at the paper's dp = 2 mm with mechanics, for the two models whose dp 2 setting
# came last: S1-S2 draws of FK and BOCF (balanced) with the spec's defaults at dp 2 (FK at 25 %,
# BOCF at 35 % of the continuum speed, 40 mm S2 sites), at most 3 restarts. AP and MS at dp 2
# with mechanics: specs/reentry-dp2-mech.yaml (seed 42, built with the defaults before FK's
# dp 2 row). n 2 (one draw each) fits a session beside training; n: 4 extends the same build.
# Build: mech2ep dataset build --spec specs/reentry-dp2-mech-fk-bocf.yaml --out data/reentry-dp2-mech-fk-bocf --seed 43 --workers 2
n: 2
dp: 2.0
electrophysiology:
  models: [FK, BOCF]
  protocols: [S1S2]
fixed:
  electrophysiology.max_restarts: 3
