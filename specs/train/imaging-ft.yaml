# Issue 35 part 3, a lever fixed before scoring (docs/imaging.md, "Trained with imaging"):
# the shipped cpu-tiny-8 fine-tuned with imaging augmentation. Its first layer's weights get a
# zero column for the mask channel (training._widened), so it starts as cpu-tiny-8 on full
# motion. Data: every training-side store of templates 1-7 (25: 14 focal, 11 reentry; the
# test templates 9-10 never), validation the template-8 stores as before (chooses nothing).
# 8 x 2,000 samples, cosine from 3e-4, seed 3, imaging as imaging-aug. Scored weights: last.pt.
# Use: mech2ep train --config specs/train/imaging-ft.yaml
data:
- data/cpu-train-focal/sims/00001.zarr
- data/cpu-train-focal/sims/00002.zarr
- data/cpu-train-focal/sims/00003.zarr
- data/cpu-train-focal/sims/00004.zarr
- data/cpu-train-focal/sims/00006.zarr
- data/cpu-train-focal/sims/00007.zarr
- data/cpu-train-focal/sims/00008.zarr
- data/cpu-train-focal/sims/00009.zarr
- data/cpu-train-focal/sims/00010.zarr
- data/cpu-train-focal/sims/00011.zarr
- data/cpu-train-focal/sims/00012.zarr
- data/cpu-train-focal/sims/00013.zarr
- data/cpu-train-focal/sims/00014.zarr
- data/cpu-train-focal/sims/00015.zarr
- data/cpu-train-reentry-c/sims/00000.zarr
- data/cpu-train-reentry-c/sims/00002.zarr
- data/cpu-train-reentry-c/sims/00003.zarr
- data/cpu-train-reentry-c/sims/00005.zarr
- data/cpu-train-reentry-c/sims/00008.zarr
- data/cpu-train-reentry-c/sims/00009.zarr
- data/cpu-train-reentry-c/sims/00010.zarr
- data/cpu-train-reentry-c/sims/00012.zarr
- data/cpu-train-reentry-c/sims/00013.zarr
- data/cpu-train-reentry-c/sims/00014.zarr
- data/cpu-train-reentry-c/sims/00015.zarr
val:
- data/cpu-train-focal/sims/00000.zarr
- data/cpu-train-focal/sims/00005.zarr
- data/cpu-train-reentry-c/sims/00001.zarr
val_fraction: 0.1
out: runs/imaging-ft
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
lr: 0.0003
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
seed: 3
device: auto
amp: true
workers: 0
backend: dense
init: pretrained
imaging:
  kinds: {full: 0.2, grid: 0.4, walls: 0.2, slices: 0.2}
  grid_spacing_mm: [2.0, 3.0, 4.0, 5.0, 6.0, 8.0]
  slice_spacing_mm: [6.0, 8.0, 10.0]
  slice_axes: {z: 0.6, x: 0.2, y: 0.2}
  clean_probability: 0.3
  noise_mm: [0.0, 1.0]
