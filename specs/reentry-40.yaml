# Issue 14.3's acceptance build: 40 S1-S2 draws of Table 3 at dp = 3 mm, all four models
# (10 each, balanced), with the spec's defaults for calibration and S2 size (AP, MS at the
# continuum speed, BOCF at 35 % of it, FK raw, 40 mm S2 sites), electrophysiology only, at
# most 3 restarts. Report its restarts and failures (mech2ep dataset info).
# Build: mech2ep dataset build --spec specs/reentry-40.yaml --out data/reentry-40 --seed 41 --workers 2
n: 40
dp: 3.0
electrophysiology:
  protocols: [S1S2]
mechanics:
  enabled: false
fixed:
  electrophysiology.max_restarts: 3
