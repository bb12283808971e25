#include "train/amp.h"

#include <ATen/autocast_mode.h>
#include <torch/version.h>

#include <cmath>
#include <stdexcept>

#if TORCH_VERSION_MAJOR > 2 || (TORCH_VERSION_MAJOR == 2 && TORCH_VERSION_MINOR >= 4)
#define HSURE_AUTOCAST_DEVICE_API 1
#endif

namespace hsure::train {

GradScaler::GradScaler(bool enabled, double init_scale, double growth_factor, double backoff_factor,
                       int64_t growth_interval)
    : enabled_(enabled), scale_(enabled ? init_scale : 1.0), growth_(growth_factor), backoff_(backoff_factor),
      interval_(growth_interval) {}

torch::Tensor GradScaler::scale(const torch::Tensor& loss) const { return enabled_ ? loss * scale_ : loss; }

void GradScaler::unscale(torch::optim::Optimizer& optimizer) {
  found_inf_ = false;
  for (auto& group : optimizer.param_groups())
    for (auto& p : group.params()) {
      if (!p.grad().defined()) continue;
      if (enabled_) p.mutable_grad().div_(scale_);
      if (!torch::isfinite(p.grad()).all().item<bool>()) found_inf_ = true;
    }
  unscaled_ = true;
}

bool GradScaler::step(torch::optim::Optimizer& optimizer) {
  if (!unscaled_) unscale(optimizer);
  unscaled_ = false;
  if (found_inf_) return false;
  optimizer.step();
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

Precision parse_precision(const std::string& s) {
  if (s == "fp32") return Precision::Fp32;
  if (s == "bf16") return Precision::Bf16;
  if (s == "fp16") return Precision::Fp16;
  throw std::runtime_error("precision '" + s + "' is not one of: fp32, bf16, fp16");
}

std::string to_string(Precision p) { return p == Precision::Fp32 ? "fp32" : p == Precision::Bf16 ? "bf16" : "fp16"; }

AutocastGuard::AutocastGuard(torch::DeviceType device, Precision precision) : device_(device) {
  if (precision == Precision::Fp32) return;
  const at::ScalarType dtype = precision == Precision::Bf16 ? at::kBFloat16 : at::kHalf;
  active_ = true;
#ifdef HSURE_AUTOCAST_DEVICE_API
  was_enabled_ = at::autocast::is_autocast_enabled(device);
  at::autocast::set_autocast_dtype(device, dtype);
  at::autocast::set_autocast_enabled(device, true);
#else
  if (device == torch::kCPU) {
    was_enabled_ = at::autocast::is_cpu_enabled();
    at::autocast::set_autocast_cpu_dtype(dtype);
    at::autocast::set_cpu_enabled(true);
  } else {
    was_enabled_ = at::autocast::is_enabled();
    at::autocast::set_autocast_gpu_dtype(dtype);
    at::autocast::set_enabled(true);
  }
#endif
  at::autocast::increment_nesting();
}

AutocastGuard::~AutocastGuard() {
  if (!active_) return;
  if (at::autocast::decrement_nesting() == 0) at::autocast::clear_cache();
#ifdef HSURE_AUTOCAST_DEVICE_API
  at::autocast::set_autocast_enabled(device_, was_enabled_);
#else
  if (device_ == torch::kCPU) at::autocast::set_cpu_enabled(was_enabled_);
  else at::autocast::set_enabled(was_enabled_);
#endif
}

}  // namespace hsure::train
