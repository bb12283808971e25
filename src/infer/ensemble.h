#pragma once
// The network side of inference (LibTorch and header-only libraries only):
// the snapshots of one run directory and their forward passes.
#include <torch/torch.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "model/inference_unet.h"
#include "model/precision.h"
#include "model/unet.h"

namespace hsure::infer {

// Which snapshots of a run form the ensemble: all of them, or the last N.
constexpr int kAllSnapshots = 0;

struct RunModel {
  std::string dir, frequency, kind;
  std::vector<int64_t> input_size;  // [H, W]
  double logvar_min = -16, logvar_max = 2;
  // The trained networks; empty once released (release_trained).
  std::vector<model::UNet> snapshots;
  std::vector<std::string> snapshot_files;
  torch::Device device = torch::kCPU;  // of the networks
  // BatchNorm-folded, dropout-free copies for plain inference, built on first use per dtype.
  std::vector<model::InferenceUNet> folded;
  torch::ScalarType folded_dtype = torch::kFloat32;
  bool heteroscedastic() const { return kind == "hsunet"; }
};

// Loads run.json and the snapshots it lists (last_snapshots: 0 all, N > 0
// the last N, -K only the K-th); throws with a clear message when the run is
// incomplete or the snapshot metadata disagree with the run.
RunModel load_run(const std::string& dir, int last_snapshots, torch::Device device);

// The three runs of a measurement must agree on network kind and input size
// and cover each frequency once; `frequencies` is the dataset's order.
void check_runs(const std::vector<RunModel>& runs, const std::vector<std::string>& frequencies);

struct NetworkOutputs {
  torch::Tensor mu;      // [T, B, 2, H, W] float32 on the CPU
  torch::Tensor log_s2;  // [T, B, 2, H, W] bounded log-variance; undefined for the 2-output baseline
};

using model::Precision;  // Fp16: CUDA only

// Every snapshot's outputs for a batch x [B, 1, H, W] in [0, 1], through the
// folded inference networks (model::InferenceUNet) in the chosen precision.
// With mc_passes > 0 only the last snapshot runs, mc_passes times with dropout
// on (MC dropout, the training network under autocast); the passes then take
// the snapshot axis.
// eager = true runs the training networks in eval mode (under autocast for
// bf16) instead of the folded copies: the reference the fast path is judged by.
NetworkOutputs run_networks(RunModel& run, const torch::Tensor& x, Precision precision, int mc_passes = 0,
                            bool eager = false);

// run_networks for every run, the folded networks of all runs together
// through model::forward_concurrently with `lanes` networks side by side
// (0: auto). The same outputs as run_networks per run, up to
// oneDNN's rounding for another thread count.
std::vector<NetworkOutputs> run_ensemble(std::vector<RunModel>& runs, const torch::Tensor& x, Precision precision,
                                         int mc_passes = 0, bool eager = false, int lanes = 0);

// The one-time work of run_ensemble(runs, x, precision, 0, false, lanes) for
// x of this shape [B, 1, H, W], without a pass: the folded networks
// (several at a time), their oneDNN primitives and reordered weights for
// the thread count each will run with, and the activation buffers. Returns
// the lanes: `lanes`, or for 0 model::auto_lanes, the networks side by side
// (faster on the CPUs measured in docs/performance.md, or within a few
// percent; tune_lanes times both where asked).
int prepare_ensemble(std::vector<RunModel>& runs, const std::vector<int64_t>& shape, Precision precision, int lanes);

// Folds every run's networks for `precision` and releases the trained ones
// (snapshots), which only MC dropout, eager passes and folding again for
// another precision need: done before prepare_ensemble, the reordered
// weights of the plans reuse the memory they held instead of touching
// fresh memory (1.5 GB for 12 width-64 networks; docs/performance.md).
void release_trained(std::vector<RunModel>& runs, Precision precision);

// The lanes for the folded networks on inputs shaped like x: model::auto_lanes
// where one timed pass of the ensemble side by side beats one with the
// networks one after another, else 1 (side by side pays for small per-thread
// work: on this 2-core machine for one frame per pass, not for four at width
// 64). Part of the setup: it builds both ways' oneDNN plans.
int tune_lanes(std::vector<RunModel>& runs, const torch::Tensor& x, Precision precision);

}  // namespace hsure::infer
