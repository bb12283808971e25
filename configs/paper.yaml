# The article's training configuration, unchanged (docs/method.md sections 7-8):
# 912 x 912 inputs, width 64, depth 4, Dropout2d 0.1; alpha MSE + beta NLL with
# beta warmed up from 0 to 0.04 over 30 epochs; AdamW lr 5e-4, weight decay
# 1e-4; cosine annealing with warm restarts, T_0 = 20, T_mult = 1, stepped per
# iteration; snapshots at the ends of epochs 20, 40, 60, 80; at most 80
# epochs, mini-batch 4, early stopping after 25 epochs without validation
# improvement, gradient clipping to L2 norm 1.0; fp16 mixed precision with
# dynamic loss scaling on the GPU.
model:
  kind: hsunet
  width: 64
  depth: 4
  dropout: 0.1
loss:
  alpha: 1.0
  beta_max: 0.04
  beta_warmup_epochs: 30
  logvar_min: -16      # bounds of the predicted log-variance (ours; docs/training.md)
  logvar_max: 2
optim:
  lr: 5.0e-4
  weight_decay: 1.0e-4
  grad_clip_norm: 1.0
schedule:
  T_0: 20
  T_mult: 1
  eta_min: 0.0
train:
  epochs: 80
  batch_size: 4
  early_stopping_patience: 25
  snapshots: [20, 40, 60, 80]
  seed: 0
precision:
  cpu: fp32
  cuda: fp16
  channels_last: true
data:
  input_size: [912, 912]
