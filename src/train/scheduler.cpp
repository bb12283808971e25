#include "train/scheduler.h"

#include "util/error.h"

#include <cmath>
#include <stdexcept>

namespace hsure::train {

CosineAnnealingWarmRestarts::CosineAnnealingWarmRestarts(torch::optim::Optimizer& optimizer, int64_t T_0,
                                                         int64_t T_mult, double eta_min, int64_t iters_per_epoch,
                                                         int64_t first_cycle, double restart_lr_scale)
    : LRScheduler(optimizer),
      opt_(optimizer),
      T_0_(T_0),
      T_mult_(T_mult),
      iters_(iters_per_epoch),
      first_cycle_(first_cycle),
      eta_min_(eta_min),
      restart_lr_scale_(restart_lr_scale) {
  if (T_0 < 1 || T_mult < 1 || iters_per_epoch < 1 || first_cycle < 0 || !(restart_lr_scale > 0) ||
      restart_lr_scale > 1)
    throw Error(
        "schedule.T_0, schedule.T_mult and the iterations per epoch must be >= 1, "
        "schedule.first_cycle_epochs >= 0 and 0 < schedule.restart_lr_scale <= 1");
  for (const auto& g : optimizer.param_groups()) base_lrs_.push_back(g.options().get_lr());
}

namespace {
double cosine(double base, double eta_min, double epoch, int64_t T_0, int64_t T_mult) {
  double T_cur, T_i;
  if (T_mult == 1) {
    T_cur = std::fmod(epoch, static_cast<double>(T_0));
    T_i = static_cast<double>(T_0);
  } else if (epoch >= T_0) {
    const int n = static_cast<int>(std::log(epoch / T_0 * (T_mult - 1) + 1) / std::log(static_cast<double>(T_mult)));
    T_cur = epoch - T_0 * (std::pow(T_mult, n) - 1) / (T_mult - 1);
    T_i = T_0 * std::pow(T_mult, n);
  } else {
    T_cur = epoch;
    T_i = static_cast<double>(T_0);
  }
  return eta_min + (base - eta_min) * (1 + std::cos(M_PI * T_cur / T_i)) / 2;
}

double scheduled(double base, double eta_min, double epoch, int64_t T_0, int64_t T_mult, int64_t first_cycle,
                 double restart_scale) {
  if (epoch < first_cycle) return cosine(base, eta_min, epoch, first_cycle, 1);
  const double e = epoch - first_cycle;
  // The first cycle: the long one, or without it the first T_0 epochs.
  const bool first = first_cycle == 0 && e < T_0;
  return eta_min + (first ? 1.0 : restart_scale) * (cosine(base, eta_min, e, T_0, T_mult) - eta_min);
}
}  // namespace

double CosineAnnealingWarmRestarts::lr_at(double epoch) const {
  return scheduled(base_lrs_.at(0), eta_min_, epoch, T_0_, T_mult_, first_cycle_, restart_lr_scale_);
}

std::vector<double> CosineAnnealingWarmRestarts::get_lrs() {
  const double epoch = static_cast<double>(step_count_) / iters_;
  std::vector<double> lrs;
  for (double b : base_lrs_)
    lrs.push_back(scheduled(b, eta_min_, epoch, T_0_, T_mult_, first_cycle_, restart_lr_scale_));
  return lrs;
}

void CosineAnnealingWarmRestarts::restore(unsigned steps) {
  step_count_ = steps;
  if (steps == 0) {
    for (std::size_t i = 0; i < base_lrs_.size(); ++i) opt_.param_groups()[i].options().set_lr(base_lrs_[i]);
    return;
  }
  // The last step() call saw step_count_ = steps - 1.
  step_count_ = steps - 1;
  step();
}

}  // namespace hsure::train
