# Fifth CPU run (issue 18, docs/learning.md "Fifth run"): the tiny network from scratch on every
# training simulation of templates 1-7, with the augmentations the ablations found harmless
# (scale 0.9-1.1, half-space crop with probability 0.5, position/displacement noise) and
# without the one that cost most (rotation) or the one not yet measured alone (subsampling).
# Use: mech2ep train --config specs/train/cpu-tiny-5.yaml $(split_by_template ... arguments) --out runs/cpu-tiny-5
size: tiny
epochs: 12
batch_size: 8
samples_per_epoch: 2000
lr: 0.001
scheduler: constant
seed: 0
# the same network computed on conv3d grids: 2.8x faster for tiny on two CPU cores
# (docs/benchmarks.md "Dense backend"); the fifth run passed it as --backend dense
backend: dense
augment: true
augmentation:
  rotation: false
  scale: [0.9, 1.1]
  crop: half-space
  crop_probability: 0.5
  crop_min_fraction: 0.5
  subsample: null
  noise_positions_mm: 0.1
  noise_displacements_mm: 0.02
