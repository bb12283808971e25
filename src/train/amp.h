#pragma once
// Mixed precision. LibTorch has no GradScaler in C++; this one follows
// torch.cuda.amp.GradScaler: scale the loss, unscale the gradients before
// clipping, skip the optimiser step when any gradient is inf/NaN (and halve
// the scale), double the scale after `growth_interval` clean steps.
#include <torch/torch.h>

#include <functional>

#include "model/precision.h"

namespace hsure::train {

class GradScaler {
 public:
  explicit GradScaler(bool enabled, double init_scale = 65536.0, double growth_factor = 2.0,
                      double backoff_factor = 0.5, int64_t growth_interval = 2000);
  bool enabled() const { return enabled_; }
  double scale() const { return scale_; }
  torch::Tensor scale(const torch::Tensor& loss) const;
  // Divides the gradients by the scale; records their total 2-norm (as
  // torch::nn::utils::clip_grad_norm_ computes it) and whether it is finite.
  void unscale(torch::optim::Optimizer& optimizer);
  // Steps (optimizer.step(), or `apply`) unless a gradient was inf/NaN;
  // returns whether it stepped.
  bool step(torch::optim::Optimizer& optimizer);
  bool step(torch::optim::Optimizer& optimizer, const std::function<void()>& apply);
  void update();
  bool found_inf() const { return found_inf_; }
  // The unscaled gradients' total 2-norm, from the last unscale.
  double grad_norm() const { return grad_norm_; }

  void save(torch::serialize::OutputArchive& archive) const;
  void load(torch::serialize::InputArchive& archive);

 private:
  bool enabled_;
  double scale_, growth_, backoff_;
  int64_t interval_, tracker_ = 0;
  bool found_inf_ = false, unscaled_ = false;
  double grad_norm_ = 0;
};

// The precision a step runs at is the model's (model/precision.h).
using model::AutocastGuard;
using model::parse_precision;
using model::Precision;
using model::resolve_precision;

}  // namespace hsure::train
