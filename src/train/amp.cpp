#include "train/amp.h"

#include <cmath>

namespace hsure::train {

GradScaler::GradScaler(bool enabled, double init_scale, double growth_factor, double backoff_factor,
                       int64_t growth_interval)
    : enabled_(enabled),
      scale_(enabled ? init_scale : 1.0),
      growth_(growth_factor),
      backoff_(backoff_factor),
      interval_(growth_interval) {}

torch::Tensor GradScaler::scale(const torch::Tensor& loss) const { return enabled_ ? loss * scale_ : loss; }

void GradScaler::unscale(torch::optim::Optimizer& optimizer) {
  // One pass over each gradient (its norm) and one synchronisation for
  // all: the norm that clipping needs, computed as clip_grad_norm_ does
  // (each gradient's, then theirs), is inf or NaN when an element is, and
  // also when it overflows float, a step worth skipping too.
  std::vector<torch::Tensor> norms;
  for (auto& group : optimizer.param_groups())
    for (auto& p : group.params()) {
      if (!p.grad().defined()) continue;
      if (enabled_) p.mutable_grad().div_(scale_);
      norms.push_back(p.grad().norm().to(torch::kFloat32));
    }
  grad_norm_ = norms.empty() ? 0.0 : torch::stack(norms).norm().item<double>();
  found_inf_ = !std::isfinite(grad_norm_);
  unscaled_ = true;
}

bool GradScaler::step(torch::optim::Optimizer& optimizer) {
  return step(optimizer, [&] { optimizer.step(); });
}

bool GradScaler::step(torch::optim::Optimizer& optimizer, const std::function<void()>& apply) {
  if (!unscaled_) unscale(optimizer);
  unscaled_ = false;
  if (found_inf_) return false;
  apply();
  return true;
}

void GradScaler::update() {
  if (!enabled_) return;
  if (found_inf_) {
    scale_ *= backoff_;
    tracker_ = 0;
  } else if (++tracker_ >= interval_) {
    scale_ *= growth_;
    tracker_ = 0;
  }
}

void GradScaler::save(torch::serialize::OutputArchive& a) const {
  a.write("scaler_scale", torch::tensor(scale_, torch::kFloat64));
  a.write("scaler_tracker", torch::tensor(tracker_, torch::kInt64));
}

void GradScaler::load(torch::serialize::InputArchive& a) {
  torch::Tensor s, t;
  a.read("scaler_scale", s);
  a.read("scaler_tracker", t);
  scale_ = s.item<double>();
  tracker_ = t.item<int64_t>();
}

}  // namespace hsure::train
