#pragma once
// The training objective of method.md section 8.
#include <torch/torch.h>

namespace hsure::train {

struct LossOptions {
  double alpha = 1.0;
  double beta_max = 0.04;
  int beta_warmup_epochs = 30;
  // Bounds of the predicted log-variance (model::bound_log_variance).
  double logvar_min = -16.0, logvar_max = 2.0;
  void Check() const;
};

// beta at the start of (0-based) epoch e: beta_max * min(1, e / warmup),
// i.e. 0 in the first epoch, reaching beta_max at epoch `warmup`.
double beta_at_epoch(const LossOptions& o, int epoch);

struct LossTerms {
  torch::Tensor loss, mse, nll;  // scalars (nll is 0 for a 2-output network)
};

// pred [B, 4 | 2, H, W]: mu_N, mu_D(, raw log s2_N, raw log s2_D); target [B, 2, H, W]
// (N*, D*); mask [B, 1, H, W] (1 = valid). Per pixel
//   MSE_s = (mu_N - N*)^2 + (mu_D - D*)^2,
//   NLL_s = sum_v (v* - mu_v)^2 / (2 s2_v) + 0.5 log s2_v,
// each averaged over the valid pixels of an image, then over the batch;
// loss = alpha MSE + beta NLL. Computed in float32 whatever the input dtype.
// Throws hsure-style std::runtime_error when an image has no valid pixel.
LossTerms hsu_loss(const torch::Tensor& pred, const torch::Tensor& target, const torch::Tensor& mask,
                   const LossOptions& options, double beta);

}  // namespace hsure::train
