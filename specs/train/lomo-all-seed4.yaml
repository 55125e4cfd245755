# Issue 33 part 2 (docs/generalisation.md, section 2): the reference (lomo-all.yaml) with seed 4, for the run-to-run spread only; the ratios stay against seed 3.
# From scratch; the three runs differ only in their 18 training stores (templates 1-7 of
# specs/cpu-train-focal.yaml seed 10 and specs/cpu-train-reentry-c.yaml seed 16, the first
# stores of each model by index), all else equal. Validation: the template-8 AP and FK stores
# (models every run sees), for the curves only: the scored weights are last.pt, fixed before.
# Use: mech2ep train --config specs/train/lomo-all.yaml
data:
- data/cpu-train-focal/sims/00004.zarr
- data/cpu-train-focal/sims/00008.zarr
- data/cpu-train-focal/sims/00012.zarr
- data/cpu-train-focal/sims/00001.zarr
- data/cpu-train-focal/sims/00009.zarr
- data/cpu-train-focal/sims/00013.zarr
- data/cpu-train-focal/sims/00002.zarr
- data/cpu-train-focal/sims/00006.zarr
- data/cpu-train-focal/sims/00003.zarr
- data/cpu-train-focal/sims/00007.zarr
- data/cpu-train-reentry-c/sims/00000.zarr
- data/cpu-train-reentry-c/sims/00008.zarr
- data/cpu-train-reentry-c/sims/00005.zarr
- data/cpu-train-reentry-c/sims/00009.zarr
- data/cpu-train-reentry-c/sims/00002.zarr
- data/cpu-train-reentry-c/sims/00010.zarr
- data/cpu-train-reentry-c/sims/00003.zarr
- data/cpu-train-reentry-c/sims/00015.zarr
val:
- data/cpu-train-focal/sims/00000.zarr
- data/cpu-train-focal/sims/00005.zarr
- data/cpu-train-reentry-c/sims/00001.zarr
val_fraction: 0.1
out: runs/lomo-all-seed4
size: tiny
network: null
voxel_size: null
displacement: frame
rate: false
window: 6
stride: 1
epochs: 8
batch_size: 8
samples_per_epoch: 2000
lr: 0.001
weight_decay: 0.01
scheduler: cosine
augment: true
augmentation:
  rotation: false
  scale:
  - 0.9
  - 1.1
  crop: half-space
  crop_probability: 0.5
  crop_min_fraction: 0.5
  subsample: null
  noise_positions_mm: 0.1
  noise_displacements_mm: 0.02
seed: 4
device: auto
amp: true
workers: 0
backend: dense
init: null
