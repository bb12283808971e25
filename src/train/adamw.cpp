#include "train/adamw.h"

#include <ATen/Parallel.h>

#include <cmath>
#include <sstream>
#include <string>
#include <type_traits>

namespace hsure::train {
namespace {

// The loop handles a parameter when it and its gradient are float32 on the
// CPU, dense and laid out alike (a channels-last weight's gradient is
// channels-last too), and so are its moments, so that one flat index walks
// all four.
bool alike(const torch::Tensor& p, const torch::Tensor& t) {
  return t.scalar_type() == torch::kFloat32 && t.is_cpu() && t.strides() == p.strides();
}

bool fusable(const torch::Tensor& p, const torch::Tensor& g, const torch::optim::AdamWOptions& o) {
  return !o.amsgrad() && p.is_cpu() && p.scalar_type() == torch::kFloat32 && p.is_non_overlapping_and_dense() &&
         alike(p, g);
}

// The optimiser state's key of a parameter: LibTorch 1.13 keys it by the
// printed address of its TensorImpl, later versions by the address itself.
template <typename Key>
Key key_of(const torch::Tensor& p) {
  if constexpr (std::is_same_v<Key, std::string>) {
    std::ostringstream s;
    s << static_cast<const void*>(p.unsafeGetTensorImpl());
    return s.str();
  } else {
    return static_cast<Key>(p.unsafeGetTensorImpl());
  }
}
auto state_key(const torch::Tensor& p) {
  using StateMap = std::decay_t<decltype(std::declval<torch::optim::Optimizer&>().state())>;
  return key_of<typename StateMap::key_type>(p);
}

// The parameter's state, made as AdamW::step makes it where it has none.
torch::optim::AdamWParamState& state_of(torch::optim::AdamW& opt, const torch::Tensor& p) {
  auto& slot = opt.state()[state_key(p)];
  if (!slot) {
    auto s = std::make_unique<torch::optim::AdamWParamState>();
    s->step(0);
    s->exp_avg(torch::zeros_like(p, at::MemoryFormat::Preserve));
    s->exp_avg_sq(torch::zeros_like(p, at::MemoryFormat::Preserve));
    slot = std::move(s);
  }
  return static_cast<torch::optim::AdamWParamState&>(*slot);
}

void update(const torch::Tensor& p, const torch::Tensor& g, torch::optim::AdamWParamState& s,
            const torch::optim::AdamWOptions& o) {
  s.step(s.step() + 1);
  const double beta1 = std::get<0>(o.betas()), beta2 = std::get<1>(o.betas());
  const double correction1 = 1 - std::pow(beta1, s.step()), correction2 = 1 - std::pow(beta2, s.step());
  // The scalars as LibTorch's float kernels see them.
  const float decay = static_cast<float>(1 - o.lr() * o.weight_decay()), b1 = static_cast<float>(beta1),
              b2 = static_cast<float>(beta2), a1 = static_cast<float>(1 - beta1), a2 = static_cast<float>(1 - beta2),
              root2 = static_cast<float>(std::sqrt(correction2)), eps = static_cast<float>(o.eps()),
              step_size = static_cast<float>(-(o.lr() / correction1));
  float* pv = p.data_ptr<float>();
  const float* gv = g.data_ptr<float>();
  float* m = s.exp_avg().data_ptr<float>();
  float* v = s.exp_avg_sq().data_ptr<float>();
  at::parallel_for(0, p.numel(), 16384, [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) {
      const float gi = gv[i];
      const float mi = m[i] * b1 + a1 * gi;
      const float vi = v[i] * b2 + a2 * gi * gi;
      m[i] = mi;
      v[i] = vi;
      pv[i] = pv[i] * decay + step_size * (mi / (std::sqrt(vi) / root2 + eps));
    }
  });
}

}  // namespace

void adamw_step(torch::optim::AdamW& opt) {
  torch::NoGradGuard ng;
  // The parameters the loop stepped, their gradients hidden from
  // LibTorch's step, which takes the others.
  std::vector<std::pair<torch::Tensor, torch::Tensor>> stepped;
  bool others = false;
  for (auto& group : opt.param_groups()) {
    const auto& o = static_cast<const torch::optim::AdamWOptions&>(group.options());
    for (auto& p : group.params()) {
      const torch::Tensor g = p.grad();
      if (!g.defined()) continue;
      if (fusable(p, g, o)) {
        auto& s = state_of(opt, p);
        if (alike(p, s.exp_avg()) && alike(p, s.exp_avg_sq())) {
          update(p, g, s, o);
          stepped.emplace_back(p, g);
          continue;
        }
      }
      others = true;
    }
  }
  if (!others) return;
  for (auto& [p, g] : stepped) p.mutable_grad() = torch::Tensor();
  opt.step();
  for (auto& [p, g] : stepped) p.mutable_grad() = g;
}

const torch::optim::AdamWParamState& adamw_state(torch::optim::AdamW& opt, const torch::Tensor& p) {
  const auto it = opt.state().find(state_key(p));
  TORCH_CHECK(it != opt.state().end() && it->second, "the parameter has no AdamW state yet");
  return static_cast<const torch::optim::AdamWParamState&>(*it->second);
}

void clip_gradients(const std::vector<torch::Tensor>& params, double total_norm, double max_norm) {
  // In float, as clip_grad_norm_ computes the factor from its float norm.
  const float coefficient = std::min(1.0f, static_cast<float>(max_norm) / (static_cast<float>(total_norm) + 1e-6f));
  if (coefficient == 1.0f) return;
  torch::NoGradGuard ng;
  for (const auto& p : params)
    if (p.grad().defined()) p.grad().mul_(coefficient);
}

}  // namespace hsure::train
