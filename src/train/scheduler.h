#pragma once
// Cosine annealing with warm restarts, PyTorch's CosineAnnealingWarmRestarts
// stepped per iteration as its documentation shows
// (`scheduler.step(epoch + i / iters)` after each optimiser step): after the
// j-th step the learning rate becomes f(j / iters) with
//   f(e) = eta_min + (base_lr - eta_min) (1 + cos(pi T_cur / T_i)) / 2.
// With first_cycle epochs > 0 one cycle of that length comes first, and the
// T_0 (T_mult) cycles follow it: f(e) is the cosine over [0, first_cycle)
// for e < first_cycle and PyTorch's schedule at e - first_cycle after.
// With restart_lr_scale s < 1 every cycle after the first peaks at s base_lr
// instead of base_lr (f - eta_min scaled by s there), as fast geometric
// ensembling restarts at a fraction of the first cycle's rate: each short
// cycle then leaves the converged network less far and comes back to it.
#include <torch/torch.h>

namespace hsure::train {

class CosineAnnealingWarmRestarts : public torch::optim::LRScheduler {
 public:
  CosineAnnealingWarmRestarts(torch::optim::Optimizer& optimizer, int64_t T_0, int64_t T_mult, double eta_min,
                              int64_t iters_per_epoch, int64_t first_cycle = 0, double restart_lr_scale = 1.0);
  unsigned steps() const { return step_count_; }
  // For resuming: the learning rates are set as if `steps` steps had been taken.
  void restore(unsigned steps);
  // f(e) for the first parameter group.
  double lr_at(double epoch) const;

 protected:
  std::vector<double> get_lrs() override;

 private:
  torch::optim::Optimizer& opt_;
  int64_t T_0_, T_mult_, iters_, first_cycle_;
  double eta_min_, restart_lr_scale_;
  std::vector<double> base_lrs_;
};

}  // namespace hsure::train
