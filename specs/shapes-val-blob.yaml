# Issue 33 part 3, training diversity, validation: paper Table 3 at dp = 3 mm with the paper's durations,
# every simulation on a random non-heart shell (geometry/shapes.py `blob`: genus 0, never a
# ring, tube or teapot) instead of a template; all four models, focal and reentry, balanced.
# The drawn template is recorded but unused (the shape replaces it).
# Build: mech2ep dataset build --spec specs/shapes-val-blob.yaml --out data/shapes-val-blob --seed 51 --workers 2
n: 8
scar: false
dp: 3.0
dt_save: [13.0, 32.0]
duration: {S1: 2600.0, S1S2: 3900.0}
geometry:
  templates: [1, 2, 3, 4, 5, 6, 7]
  shapes: [blob]
  shape_fraction: 1.0
electrophysiology:
  protocols: [S1, S1S2]
fixed:
  electrophysiology.max_restarts: 3
