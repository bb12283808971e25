#include "train/loss.h"

#include "util/error.h"

#include <stdexcept>

#include "model/unet.h"

namespace hsure::train {

void LossOptions::Check() const {
  if (alpha < 0 || beta_max < 0 || beta_warmup_epochs < 0)
    throw Error("loss.alpha, loss.beta_max and loss.beta_warmup_epochs must be >= 0");
  if (!(logvar_max > logvar_min)) throw Error("loss.logvar_min must be below loss.logvar_max");
  if (!(logvar_init > logvar_min && logvar_init < logvar_max))
    throw Error("loss.logvar_init must lie between loss.logvar_min and loss.logvar_max");
  if (nll != "joint" && nll != "detached_mean" && nll != "beta_nll")
    throw Error("loss.nll must be joint, detached_mean or beta_nll, got '" + nll + "'");
  if (nll_residual != "channels" && nll_residual != "phase")
    throw Error("loss.nll_residual must be channels or phase, got '" + nll_residual + "'");
  if (!(beta_nll_exponent >= 0 && beta_nll_exponent <= 1)) throw Error("loss.beta_nll_exponent must be in [0, 1]");
}

double beta_at_epoch(const LossOptions& o, int epoch) {
  if (o.beta_warmup_epochs == 0) return o.beta_max;
  return o.beta_max * std::min(1.0, static_cast<double>(epoch) / o.beta_warmup_epochs);
}

LossTerms hsu_loss(const torch::Tensor& pred_in, const torch::Tensor& target_in, const torch::Tensor& mask_in,
                   const LossOptions& o, double beta) {
  const auto pred = pred_in.to(torch::kFloat32), target = target_in.to(torch::kFloat32),
             mask = mask_in.to(torch::kFloat32);
  if (pred.dim() != 4 || (pred.size(1) != 4 && pred.size(1) != 2) || target.size(1) != 2 || mask.size(1) != 1)
    throw Error("hsu_loss: expected pred [B, 4|2, H, W], target [B, 2, H, W], mask [B, 1, H, W]");
  const auto count = mask.sum({1, 2, 3});
  if (count.min().item<float>() < 0.5)
    throw Error(
        "a training image has no valid pixel in its composite mask: check the dataset "
        "(hsure-data inspect) or the amplitude and height thresholds");
  const auto mu = pred.slice(1, 0, 2);
  const auto r2 = (mu - target).pow(2);
  LossTerms t;
  t.mse = ((r2.sum(1, true) * mask).sum({1, 2, 3}) / count).mean();
  if (pred.size(1) == 4) {
    const auto log_s2 = model::bound_log_variance(pred.slice(1, 2, 4), o.logvar_min, o.logvar_max);
    const auto mu_nll = o.nll == "detached_mean" ? mu.detach() : mu;
    torch::Tensor nll_px;
    if (o.nll_residual == "phase") {
      // u = mu / |mu|, held constant. phi = atan2(N, D), so a change of the
      // phasor moves the phase by (u_D dN - u_N dD) / |mu|: only its
      // component across u. Written with mu itself and a tiny floor so that a
      // phasor of exactly zero (an untrained network, a masked pixel) gives
      // the mean of the two variances instead of 0 / 0.
      constexpr double kFloor = 1e-12;
      const auto m = mu.detach();
      const auto m_n = m.slice(1, 0, 1), m_d = m.slice(1, 1, 2);
      const auto e = mu_nll - target;
      const auto across =
          (e.slice(1, 0, 1) * m_d - e.slice(1, 1, 2) * m_n) * torch::rsqrt(m_n.pow(2) + m_d.pow(2) + 2 * kFloor);
      const auto w_n = m_d.pow(2) + kFloor, w_d = m_n.pow(2) + kFloor;
      const auto s2_t =
          (w_n * torch::exp(log_s2.slice(1, 0, 1)) + w_d * torch::exp(log_s2.slice(1, 1, 2))) / (w_n + w_d);
      nll_px = across.pow(2) / (2 * s2_t) + 0.5 * torch::log(s2_t);
      if (o.nll == "beta_nll") nll_px = nll_px * s2_t.detach().pow(o.beta_nll_exponent);
    } else {
      // r2 itself under joint and beta_nll: the graph, and so the rounding of
      // the gradient, of the article's loss as it always was.
      const auto r2_nll = o.nll == "detached_mean" ? (mu_nll - target).pow(2) : r2;
      auto nll_v = r2_nll * torch::exp(-log_s2) * 0.5 + 0.5 * log_s2;
      if (o.nll == "beta_nll") nll_v = nll_v * torch::exp(o.beta_nll_exponent * log_s2).detach();
      nll_px = nll_v.sum(1, true);
    }
    t.nll = ((nll_px * mask).sum({1, 2, 3}) / count).mean();
  } else {
    t.nll = torch::zeros({}, pred.options());
  }
  t.loss = o.alpha * t.mse + beta * t.nll;
  return t;
}

}  // namespace hsure::train
