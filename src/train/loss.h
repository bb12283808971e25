#pragma once
// The training objective of docs/method.md section 8.
#include <torch/torch.h>

namespace hsure::train {

struct LossOptions {
  double alpha = 1.0;
  double beta_max = 0.04;
  int beta_warmup_epochs = 30;
  // Bounds of the predicted log-variance (model::bound_log_variance).
  double logvar_min = -16.0, logvar_max = 2.0;
  // Initial bias of the two log-variance channels of the head (the
  // article's network starts at 0, a variance of 1 in full-scale units,
  // several orders above any label noise; a value near the log of the PSP
  // label variance removes that transient). 0 keeps the layer's default
  // initialisation (a small uniform bias around 0, as in the article).
  double logvar_init = 0.0;
  // How the NLL term trains the network:
  //   joint          the article: the NLL's gradient reaches means and variances
  //   detached_mean  the NLL sees the means as constants: means learn from the
  //                  MSE alone, variances from the NLL alone
  //   beta_nll       Seitzer et al. (ICLR 2022): each pixel's NLL weighted by
  //                  stop_gradient(s2 ^ beta_nll_exponent), which undoes the
  //                  1/s2 down-weighting of hard pixels in the mean fit
  //                  (exponent 0: joint; 1: the means' gradient is the MSE's)
  std::string nll = "joint";
  double beta_nll_exponent = 0.5;
  // Which residual the NLL fits:
  //   channels  the article: N and D each, with its own variance
  //   phase     only the component across the phasor (the one that moves
  //             the phase), t = (mu_N - N*) u_D - (mu_D - D*) u_N with u = mu / |mu|
  //             (a constant to the gradient), under the variance the
  //             propagation of docs/method.md gives it, s2_t = u_D^2 s2_N
  //             + u_N^2 s2_D, so that s2_t / |mu|^2 is the s2_phi of
  //             inference. An error of the amplitude (along u) moves no
  //             phase, but under `channels` it widens s2_N and s2_D and so
  //             s2_phi; the means keep the MSE of both channels.
  std::string nll_residual = "channels";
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
//   NLL_s = sum_v (v* - mu_v)^2 / (2 s2_v) + 0.5 log s2_v
// (nll_residual phase: t^2 / (2 s2_t) + 0.5 log s2_t, see LossOptions),
// each averaged over the valid pixels of an image, then over the batch;
// loss = alpha MSE + beta NLL (the NLL's gradient as options.nll says; its
// value is the same in every mode except beta_nll, whose per-pixel weights
// multiply it, s2 being s2_t under nll_residual phase). Computed in float32
// whatever the input dtype.
// Throws hsure-style std::runtime_error when an image has no valid pixel.
LossTerms hsu_loss(const torch::Tensor& pred, const torch::Tensor& target, const torch::Tensor& mask,
                   const LossOptions& options, double beta);

}  // namespace hsure::train
