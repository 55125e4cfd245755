# Issue 33 part 1, SPH-only levers (docs/generalisation.md, section 1, "Training with less drag
# and coarser clouds"), the candidate: the 25 heart stores + every complete drag-train store,
# with the density augmentation. From cpu-tiny-8, the shape study's schedule; scored at last.pt.
# Stores: specs/cpu-train-focal.yaml s10, cpu-train-reentry-c.yaml s16 (cpu-tiny-8's split),
# specs/drag-train.yaml s70, validation + specs/drag-val.yaml s71 (SPH only; no FEM data). Use:
# mech2ep train --config specs/train/drag-density-1.yaml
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
- data/drag-train/sims/00000.zarr
- data/drag-train/sims/00002.zarr
- data/drag-train/sims/00003.zarr
- data/drag-train/sims/00004.zarr
- data/drag-train/sims/00005.zarr
- data/drag-train/sims/00006.zarr
- data/drag-train/sims/00007.zarr
- data/drag-train/sims/00008.zarr
- data/drag-train/sims/00010.zarr
- data/drag-train/sims/00011.zarr
- data/drag-train/sims/00012.zarr
- data/drag-train/sims/00013.zarr
- data/drag-train/sims/00014.zarr
- data/drag-train/sims/00015.zarr
- data/drag-train/sims/00016.zarr
- data/drag-train/sims/00017.zarr
- data/drag-train/sims/00018.zarr
- data/drag-train/sims/00019.zarr
- data/drag-train/sims/00020.zarr
- data/drag-train/sims/00021.zarr
- data/drag-train/sims/00022.zarr
- data/drag-train/sims/00023.zarr
val:
- data/cpu-train-focal/sims/00000.zarr
- data/cpu-train-focal/sims/00005.zarr
- data/cpu-train-reentry-c/sims/00001.zarr
- data/cpu-train-reentry-c/sims/00006.zarr
- data/cpu-train-reentry-c/sims/00007.zarr
- data/drag-val/sims/00000.zarr
- data/drag-val/sims/00001.zarr
- data/drag-val/sims/00002.zarr
- data/drag-val/sims/00003.zarr
- data/drag-val/sims/00004.zarr
- data/drag-val/sims/00005.zarr
- data/drag-val/sims/00006.zarr
- data/drag-val/sims/00007.zarr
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
  subsample: voxel
  noise_positions_mm: 0.1
  noise_displacements_mm: 0.02
  voxel_mm:
  - 3.0
  - 7.0
  subsample_probability: 0.5
seed: 3
device: auto
amp: true
workers: 0
backend: dense
out: runs/drag-density-1
epochs: 4
lr: 0.0002
init: src/mech2ep/pretrained/cpu-tiny-8.pt
