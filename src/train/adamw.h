#pragma once
// AdamW's step in one pass per parameter, and gradient clipping by a norm
// already known.
#include <torch/torch.h>

namespace hsure::train {

// One step of `opt`, the update LibTorch's AdamW::step makes (decoupled
// weight decay, bias corrections in double, the same state), each
// parameter's in one loop over its value, gradient and two moments
// instead of eight ATen operators: at the widths we train on the CPU the
// optimiser's time was mostly operator dispatch. The moments stay in the
// optimiser's own state, so checkpoints keep LibTorch's format and a run
// may resume with either. Float32 CPU parameters whose gradient and
// moments share their layout go through the loop; any other parameter
// (CUDA, another dtype, amsgrad) through LibTorch's step.
void adamw_step(torch::optim::AdamW& opt);

// A parameter's state in `opt` (after its first step), whichever way this
// LibTorch keys it.
const torch::optim::AdamWParamState& adamw_state(torch::optim::AdamW& opt, const torch::Tensor& p);

// Scales every gradient by min(1, max_norm / (total_norm + 1e-6)), as
// torch::nn::utils::clip_grad_norm_ does, with the total norm computed
// already (GradScaler::unscale's pass); a factor of 1 leaves them as they are.
void clip_gradients(const std::vector<torch::Tensor>& params, double total_norm, double max_norm);

}  // namespace hsure::train
