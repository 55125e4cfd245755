# Issue 33 part 3, the control (docs/generalisation.md, section 3): the blob run's budget and
# schedule on the heart stores alone (cpu-tiny-8's of specs/cpu-train-focal.yaml seed 10 and
# specs/cpu-train-reentry-c.yaml seed 16); the same validation stores, blobs included.
# Use: mech2ep train --config specs/train/shapes-hearts-1.yaml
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
- data/cpu-train-reentry-c/sims/00006.zarr
- data/cpu-train-reentry-c/sims/00007.zarr
- data/shapes-val-blob/sims/00000.zarr
- data/shapes-val-blob/sims/00001.zarr
- data/shapes-val-blob/sims/00002.zarr
- data/shapes-val-blob/sims/00003.zarr
- data/shapes-val-blob/sims/00005.zarr
- data/shapes-val-blob/sims/00006.zarr
- data/shapes-val-blob/sims/00007.zarr
val_fraction: 0.1
size: tiny
network: null
voxel_size: null
displacement: frame
rate: false
window: 6
stride: 1
batch_size: 8
samples_per_epoch: 2000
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
out: runs/shapes-hearts-1
epochs: 4
lr: 0.0002
init: src/mech2ep/pretrained/cpu-tiny-8.pt
