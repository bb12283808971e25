# The article's recipe scaled to this 2-core machine: 128 x 128 inputs
# (configs/rigs/cpu-128.yaml), width 16, a 10-epoch cosine cycle over 40
# epochs so that the ensemble still gets 4 snapshots, each at the bottom of a
# cycle; beta reaches 0.04 after 15 epochs (the article: 30 of 80). bf16
# autocast on the CPU (docs/performance.md: same validation loss as fp32).
model:
  kind: hsunet
  width: 16
  depth: 4
  dropout: 0.1
loss:
  alpha: 1.0
  beta_max: 0.04
  beta_warmup_epochs: 15
  logvar_min: -16
  logvar_max: 2
optim:
  lr: 5.0e-4
  weight_decay: 1.0e-4
  grad_clip_norm: 1.0
schedule:
  T_0: 10
  T_mult: 1
  eta_min: 0.0
train:
  epochs: 40
  batch_size: 4
  early_stopping_patience: 20
  snapshots: [10, 20, 30, 40]
  seed: 0
precision:
  cpu: auto
  cuda: fp16
  channels_last: true
data:
  input_size: [128, 128]
