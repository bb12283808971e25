# Our CPU-scale recipe (bench/accuracy.sh measures it against the article's
# recipe at the same budget, docs/accuracy.md): the article's network and
# objective at 128 x 128, width 16, 44 epochs, with six changes:
# - the log-variance head starts at a variance near the early residuals
#   (loss.logvar_init: -5, a standard deviation of 0.08 full-scale units)
#   instead of near 1. Not lower: a first try at -8 (near the residual a
#   trained network reaches) made the NLL's variance gradient, through the
#   shared decoder and the gradient clipping, slow the means' training 4x in
#   the first epochs;
# - one long first cycle (32 epochs) and then three short ones (4 epochs),
#   so that all four snapshots (32, 36, 40, 44) come from a converged network;
# - a learning rate of 4e-3 instead of the article's 5e-4: the article's
#   rate is made for its far longer training, and in the ~1,600 steps of this
#   budget the means are still far from converged with it. Measured by
#   bench/accuracy.sh on 3 seeds (docs/accuracy.md, commit 3ff8c24): the
#   previous rates (5e-4, log-variance rows at 5e-2) gave x1.25 / x1.40 /
#   x1.16 the wrapped MAE high / mid / low, x1.35 the height MAE and x1.35
#   the order errors (the height and the order errors worse on every seed);
#   the mid and low frequencies' raw variance is wider at 4e-3 (raw 1-sigma
#   coverage 0.88 / 0.92 against 0.78 / 0.88): their errors fell more than
#   the variance learnt from the noisy labels. 1e-3, 2e-3 and 8e-3 on the
#   high frequency gave less (docs/accuracy.md, "What was tried");
# - the log-variance rows of the head learn 12.5x faster than the rest
#   (optim.logvar_lr_multiplier; at the article's rate they learnt 100x
#   faster, the same 5e-2): Adam moves each parameter by about lr per step, so
#   in the ~1,600 steps of this budget the log-variance bias could move by well
#   under one nat at the article's rate, while the residual variance falls by
#   several. With the article's rate the trained variance stayed at its
#   initial e^-5 (10x the test residual) and nearly constant over the image.
#   100x at 4e-3 (4e-1) gave x1.45 the height MAE and x1.54 the order errors
#   (lower on 1 of 3 seeds each), with the same wrapped MAE.
# - no dropout (model.dropout: 0; the article's 0.1): measured on 3 seeds in
#   the benchmark of commit bbc76ff, dropout 0 gave x0.93 the high-frequency
#   wrapped MAE and x0.96 the height MAE, lower on every seed, and a raw
#   1-sigma coverage of 0.85 against 0.92: with dropout on while the variance
#   learns, it learns the larger residuals of the training-mode network.
#   MC dropout needs a network trained with dropout (bench/accuracy.sh trains
#   one for that row).
# - the NLL of the phase residual only (loss.nll_residual: phase): of the
#   component of the (N, D) residual across the predicted phasor, under the
#   variance the propagation gives it, so the variance fits the phase error
#   and an amplitude error no longer widens it; and the means' NLL-weighted
#   fit (beta / s2 outweighs the MSE's 2 once the variances are small) goes
#   to the phase instead of the amplitude. Measured by bench/accuracy_levers.sh
#   against the article's NLL on all three frequencies (docs/accuracy-levers.md,
#   3 seeds at the demo's scale, commit fb90ccc): x0.77 the height MAE, x0.89 /
#   x0.81 / x0.63 the wrapped MAE high / mid / low, x0.80 the order errors, lower
#   on every seed, in distribution and on the shifted set; Spearman(s_phi,
#   |error|) 0.48 / 0.44 / 0.25 against 0.39 / 0.32 / 0.20, and a raw
#   high-frequency 1-sigma coverage of 0.72 against 0.84.
# - the high frequency's network trains 64 epochs instead of 44 (a 52-epoch
#   first cycle, then the same three 4-epoch cycles: per_frequency.high
#   below; docs/training.md). Its wrapped phase carries the finest fringes
#   and was the furthest from the label floor; measured by bench/accuracy.sh
#   on 3 seeds at commit 294f043 (66 epochs, a 54-epoch first cycle): x0.89
#   the high-frequency wrapped MAE and x0.92 the height MAE, lower on every
#   seed, and on the judging set an ensemble no worse than its best snapshot
#   in wrapped MAE on every seed (0.998 / 0.994 / 0.996 of it; at 44 epochs
#   0.993 / 1.001 / 1.058), for 1.5x that network's training time. The mid
#   and low frequencies' networks stay at 44: their wrapped MAE is already
#   within 4x the label floor (2.3x and 3.8x on the judging set).
# The NLL trains means and variances jointly, as in the article: the
# detached-mean NLL (the means from the MSE alone), which the first benchmark
# used, gave a 1.4x larger high-frequency wrapped MAE on every seed.
model:
  kind: hsunet
  width: 16
  depth: 4
  dropout: 0
loss:
  alpha: 1.0
  beta_max: 0.04
  beta_warmup_epochs: 12
  logvar_min: -16
  logvar_max: 2
  logvar_init: -5
  nll: joint
  beta_nll_exponent: 0.5
  nll_residual: phase
optim:
  lr: 4.0e-3
  weight_decay: 1.0e-4
  grad_clip_norm: 1.0
  logvar_lr_multiplier: 12.5
schedule:
  T_0: 4
  T_mult: 1
  eta_min: 0.0
  first_cycle_epochs: 32
train:
  epochs: 44
  batch_size: 4
  accumulation: 1
  early_stopping_patience: 44
  snapshots: [32, 36, 40, 44]
  seed: 0
precision:
  cpu: auto
  cuda: fp16
  channels_last: true
data:
  input_size: [128, 128]
per_frequency:
  high:
    train: {epochs: 64, snapshots: [52, 56, 60, 64], early_stopping_patience: 64}
    schedule: {first_cycle_epochs: 52}
