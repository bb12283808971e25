#pragma once
// The trainer: one network for one fringe frequency (docs/method.md section 8).
// Depends on LibTorch and header-only libraries only, so it builds against a
// CUDA LibTorch with nothing else; data arrive through TrainData.
//
// Run directory (read by hsure-infer; docs/training.md):
//   config.yaml            the effective configuration
//   run.json               frequency, network, input size, snapshots, status
//   metrics.jsonl, .csv    one record per epoch
//   checkpoints/last.pt    model + optimiser + scheduler + scaler + RNG + epoch + config
//   checkpoints/best.pt    the same at the best validation epoch
//   snapshots/epoch_NNNN.pt  network weights and metadata for the ensemble
#include <torch/torch.h>

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "model/run_info.h"
#include "model/snapshot.h"
#include "model/unet.h"
#include "train/amp.h"
#include "train/distributed.h"
#include "train/loss.h"

namespace hsure::train {

struct TrainConfig {
  // model
  std::string kind = "hsunet";  // hsunet | unet (the enhanced U-Net baseline)
  int64_t width = 64, depth = 4;
  double dropout = 0.1;
  std::string upsample = "pixel_shuffle";  // or "transposed": the same function, computed directly
  LossOptions loss;
  // optimiser (AdamW)
  double lr = 5e-4, weight_decay = 1e-4, grad_clip_norm = 1.0;
  // The two log-variance rows of the head are trained as k * theta: Adam moves
  // each parameter by about lr per step whatever its gradient, so with k > 1
  // the log-variance can follow the residual as it falls (1 in the article).
  // Snapshots store the folded weights k * theta; checkpoints store theta.
  double logvar_lr_multiplier = 1.0;
  // schedule (cosine annealing with warm restarts, per iteration)
  int64_t T_0 = 20, T_mult = 1;
  double eta_min = 0.0;
  // A first cycle of this many epochs before the T_0 cycles (0: none), so
  // that the snapshots at the ends of the short cycles after it are all taken
  // from a converged network (fast geometric ensembling, Garipov et al. 2018).
  int64_t first_cycle_epochs = 0;
  // The peak rate of every cycle after the first, as a fraction of optim.lr
  // (1: every restart returns to optim.lr, as in the article).
  double restart_lr_scale = 1.0;
  // loop
  int epochs = 80, batch_size = 4, early_stopping_patience = 25;
  // Micro-batches of batch_size accumulated per optimiser step (per process).
  int accumulation = 1;
  std::vector<int> snapshots = {20, 40, 60, 80};
  std::uint64_t seed = 0;
  // Mirror each training image along its fringes with probability 1/2: the
  // flip keeps the phase of every pixel, so image and labels stay a valid
  // pair (a flip across the fringes would reverse the phase; docs/training.md).
  bool flip_along_fringes = false;
  // precision: autocast dtype per device type; fp16 on CUDA uses the GradScaler
  std::string precision_cpu = "fp32", precision_cuda = "fp16";
  bool channels_last = true;
  // data
  std::vector<int> input_size = {912, 912};  // [height, width] the dataset must have
  // The most memory (MB) the decoded splits may take to be kept after their
  // first read instead of read from the file for every batch (a split that
  // does not fit is read every time); -1: a quarter of the memory free at
  // the start, divided among this node's processes; 0: never kept. The
  // results do not depend on it.
  int64_t cache_mb = -1;

  void Check() const;
};

struct Batch {
  torch::Tensor input, target, mask;  // [B,1,H,W], [B,2,H,W], [B,1,H,W]
};

class TrainData {
 public:
  virtual ~TrainData() = default;
  virtual int64_t size() const = 0;
  virtual Batch get(const std::vector<int64_t>& indices) = 0;
  virtual std::vector<int64_t> image_size() const = 0;  // [H, W]
  // The batch dimension along which the fringes run (the phase is constant
  // along it): 3 when the phase varies down the image, 2 when across it;
  // -1 when unknown, which train.flip_along_fringes refuses.
  virtual int64_t fringe_dim() const { return -1; }
};

// Mirrors each example of b along dim with probability 1/2 (drawn from
// LibTorch's default generator), its input, targets and mask alike.
void flip_along_fringes(Batch& b, int64_t dim);

struct EpochRecord {
  int epoch = 0;  // 1-based
  double lr = 0, beta = 0, loss = 0, mse = 0, nll = 0, val_loss = 0, val_mse = 0, val_nll = 0, seconds = 0,
         images_per_second = 0;
  int skipped_steps = 0;
  nlohmann::json to_json() const;
};

struct TrainResult {
  std::string status;  // completed | early_stopped
  int epochs_run = 0, best_epoch = 0;
  double best_val = 0;
  std::vector<std::string> snapshots;
  std::vector<EpochRecord> history;
};

struct TrainOptions {
  std::string out_dir;
  torch::Device device = torch::kCPU;
  std::string config_yaml;  // stored with every checkpoint and as config.yaml
  // What run.json records beside the configuration: frequency, dataset,
  // device, threads, launcher (the trainer fills in the rest).
  model::RunInfo run;
  bool resume = false;
  bool progress = true;
  // The data-parallel group (null: one process). Rank 0 alone writes the run
  // directory; every rank needs the checkpoint for --resume.
  Group* group = nullptr;
  std::function<void(const std::string&)> log = [](const std::string&) {};
};

// The micro-batches of one replica in an epoch. A step takes one micro-batch
// from each of `replicas` = world size x accumulation replicas; process r
// runs replicas r*A .. r*A + A-1. LibTorch's DistributedRandomSampler, with
// the permutation drawn from (seed, epoch) alone, so it is the same on every
// rank and after --resume, and equal shares padded by repetition. Any split
// of the same replica count into processes and accumulation sees the same
// micro-batches.
std::vector<std::vector<int64_t>> replica_batches(int64_t n, int64_t batch_size, std::uint64_t seed, int epoch,
                                                  int replicas, int replica);

TrainResult train(const TrainConfig& config, TrainData& train_data, TrainData& val_data, const TrainOptions& options);

// Snapshot files are the model's (model/snapshot.h).
using model::load_snapshot;
using model::save_snapshot;
using model::Snapshot;

// Reads the configuration stored in a checkpoint (for --resume).
std::string checkpoint_config(const std::string& path);

}  // namespace hsure::train
