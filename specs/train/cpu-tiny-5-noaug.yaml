# The controlled test of augmentation at 68 hearts (issue 18.1, docs/learning.md "Fifth run"):
# cpu-tiny-5's data, seed, network, backend, lr and samples per epoch, with augmentation off.
# Its validation MAE by epoch (the same 14 template-8 stores) is compared with cpu-tiny-5's at
# equal samples seen.
# Use: mech2ep train --config specs/train/cpu-tiny-5-noaug.yaml \
#        $(the data and val lists of docs/results/cpu-tiny-5-split.json) --out runs/cpu-tiny-5-noaug
size: tiny
epochs: 8
batch_size: 8
samples_per_epoch: 2000
lr: 0.001
scheduler: constant
seed: 0
backend: dense
augment: false
