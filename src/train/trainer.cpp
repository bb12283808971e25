#include "train/trainer.h"

#include <ATen/record_function.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>

#include "model/run_directory.h"
#include "train/adamw.h"
#include "train/scheduler.h"
#include "util/atomic_file.h"
#include "util/error.h"
#include "util/hash.h"
#include "util/progress.h"
#include "util/version.h"

namespace fs = std::filesystem;

namespace hsure::train {

void TrainConfig::Check() const {
  check(kind == "hsunet" || kind == "unet", "model.kind must be hsunet or unet, got '" + kind + "'");
  check(width >= 1 && depth >= 1 && dropout >= 0 && dropout < 1,
        "model.width, model.depth >= 1 and 0 <= model.dropout < 1");
  check(upsample == "pixel_shuffle" || upsample == "transposed", "model.upsample must be pixel_shuffle or transposed");
  loss.Check();
  check(lr > 0 && weight_decay >= 0 && grad_clip_norm >= 0,
        "optim.lr > 0, optim.weight_decay >= 0, optim.grad_clip_norm >= 0");
  check(logvar_lr_multiplier > 0 && std::isfinite(logvar_lr_multiplier),
        "optim.logvar_lr_multiplier must be a finite number > 0 (1: the article)");
  check(T_0 >= 1 && T_mult >= 1 && eta_min >= 0, "schedule.T_0 >= 1, schedule.T_mult >= 1, schedule.eta_min >= 0");
  check(first_cycle_epochs >= 0, "schedule.first_cycle_epochs must be >= 0 (0: every cycle lasts T_0)");
  check(restart_lr_scale > 0 && restart_lr_scale <= 1,
        "schedule.restart_lr_scale must be in (0, 1] (1: every restart returns to optim.lr)");
  check(epochs >= 1 && batch_size >= 1 && early_stopping_patience >= 1 && accumulation >= 1,
        "train.epochs, train.batch_size, train.early_stopping_patience and train.accumulation must be >= 1");
  for (int s : snapshots) {
    check(s >= 1, "train.snapshots are 1-based epoch numbers");
    check(s <= epochs, "train.snapshots lists epoch " + std::to_string(s) + " but train.epochs is " +
                           std::to_string(epochs) +
                           ": that snapshot would never be taken; raise train.epochs or "
                           "list only epochs up to it");
  }
  resolve_precision(precision_cpu, torch::kCPU);
  resolve_precision(precision_cuda, torch::kCUDA);
  check(precision_cpu != "fp16", "precision.cpu: fp16 autocast is not supported on CPUs, use bf16, fp32 or auto");
  check(input_size.size() == 2 && input_size[0] > 0 && input_size[1] > 0, "data.input_size must be [height, width]");
  check(cache_mb >= -1, "data.cache_mb must be -1 (a quarter of the free memory), 0 (off) or a size in MB");
}

nlohmann::json EpochRecord::to_json() const {
  return {{"epoch", epoch},
          {"lr", lr},
          {"beta", beta},
          {"loss", loss},
          {"mse", mse},
          {"nll", nll},
          {"val_loss", val_loss},
          {"val_mse", val_mse},
          {"val_nll", val_nll},
          {"seconds", seconds},
          {"images_per_second", images_per_second},
          {"skipped_steps", skipped_steps}};
}

std::vector<std::vector<int64_t>> replica_batches(int64_t n, int64_t batch_size, std::uint64_t seed, int epoch,
                                                  int replicas, int replica) {
  HSURE_CHECK(n > 0 && batch_size > 0 && replicas > 0 && replica >= 0 && replica < replicas,
              "bad replica_batches arguments");
  torch::data::samplers::DistributedRandomSampler sampler(
      static_cast<std::size_t>(n), static_cast<std::size_t>(replicas), static_cast<std::size_t>(replica), true);
  // The sampler seeds std::mt19937 (32 bits) with its epoch number.
  sampler.set_epoch(static_cast<std::uint32_t>(mix64(seed ^ mix64(static_cast<std::uint64_t>(epoch) + 0x5eed))));
  sampler.reset();
  std::vector<std::vector<int64_t>> out;
  while (auto b = sampler.next(static_cast<std::size_t>(batch_size))) out.emplace_back(b->begin(), b->end());
  return out;
}

void flip_along_fringes(Batch& b, int64_t dim) {
  HSURE_CHECK(dim == 2 || dim == 3, "flip_along_fringes needs dim 2 or 3");
  const auto flip = (torch::rand({b.input.size(0)}) < 0.5).view({-1, 1, 1, 1});
  for (torch::Tensor* t : {&b.input, &b.target, &b.mask}) *t = torch::where(flip, t->flip({dim}), *t);
}

namespace {

// Keeps the records of epochs 1..last_epoch: a run killed after an epoch was
// logged but before its checkpoint was written repeats that epoch on --resume.
void keep_records_up_to(const fs::path& path, int last_epoch, bool csv) {
  if (!fs::exists(path)) return;
  std::ifstream in(path);
  std::string line, kept;
  for (bool first = true; std::getline(in, line); first = false) {
    if (line.empty()) continue;
    int epoch = 0;
    if (csv && first) {
      kept += line + "\n";
      continue;
    }
    try {
      epoch = csv ? std::stoi(line.substr(0, line.find(','))) : nlohmann::json::parse(line).at("epoch").get<int>();
    } catch (const std::exception&) {
      continue;  // a line cut by the kill
    }
    if (epoch <= last_epoch) kept += line + "\n";
  }
  in.close();
  write_file_atomic(path.string(), kept);
}

model::UNet build(const TrainConfig& c) {
  model::UNet net = model::make_network(c.kind, c.width, c.depth, c.dropout);
  if (c.upsample == "transposed") net->set_upsample(model::UpsampleMode::Transposed);
  // 0 keeps the layer's own initialisation (a bias uniform in +-1/sqrt(fan_in)
  // around 0, as the article's network starts).
  if (net->head->out_channels() == 4 && c.loss.logvar_init != 0.0) {
    torch::NoGradGuard ng;
    net->head->bias.slice(0, 2, 4).fill_(c.loss.logvar_init);
  }
  // theta = (initial weights) / k: the network starts as the same function.
  if (net->head->out_channels() == 4 && c.logvar_lr_multiplier != 1.0) {
    torch::NoGradGuard ng;
    net->head->weight.slice(0, 2, 4).div_(c.logvar_lr_multiplier);
    net->head->bias.slice(0, 2, 4).div_(c.logvar_lr_multiplier);
  }
  return net;
}

// The network's output in the training parametrisation (log-variance rows k * theta).
torch::Tensor forward_trained(model::UNet& net, const torch::Tensor& x, double logvar_multiplier) {
  auto y = net->forward(x);
  if (logvar_multiplier == 1.0 || y.size(1) != 4) return y;
  auto gain = torch::ones({1, 4, 1, 1}, y.options());
  gain.slice(1, 2, 4).fill_(logvar_multiplier);
  return y * gain;
}

// A snapshot holds the network users run: the head's log-variance rows folded
// (k * theta), the training parameters restored exactly afterwards.
void save_folded_snapshot(const std::string& path, model::UNet& net, const nlohmann::json& meta,
                          double logvar_multiplier) {
  if (logvar_multiplier == 1.0 || net->head->out_channels() != 4) return model::save_snapshot(path, net, meta);
  torch::NoGradGuard ng;
  const auto weight = net->head->weight.detach().clone(), bias = net->head->bias.detach().clone();
  net->head->weight.slice(0, 2, 4).mul_(logvar_multiplier);
  net->head->bias.slice(0, 2, 4).mul_(logvar_multiplier);
  struct Restore {
    model::UNet& net;
    const torch::Tensor &weight, &bias;
    ~Restore() {
      net->head->weight.copy_(weight);
      net->head->bias.copy_(bias);
    }
  } restore{net, weight, bias};
  model::save_snapshot(path, net, meta);
}

// contiguous(ChannelsLast) keeps a tensor whose strides fit channels-last
// too (one channel: the network's input and its first convolution's
// weights), and the convolutions read such a tensor as NCHW: the first
// block then ran in NCHW, and its ReLU's backward met channels-last
// gradients at a third of its speed. Restrided explicitly, as PyTorch's
// Module.to(memory_format=...) does.
torch::Tensor channels_last(const torch::Tensor& t) {
  if (t.suggest_memory_format() == at::MemoryFormat::ChannelsLast) return t;
  return torch::empty_like(t, at::MemoryFormat::ChannelsLast).copy_(t);
}

void to_channels_last(model::UNet& net) {
  torch::NoGradGuard ng;
  for (auto& p : net->parameters())
    if (p.dim() == 4) p.set_data(channels_last(p));
}

struct State {
  int next_epoch = 0;
  double best_val = std::numeric_limits<double>::infinity();
  int best_epoch = 0, since_best = 0;
  std::vector<std::string> snapshots;
};

void save_checkpoint(const std::string& path, model::UNet& net, torch::optim::Optimizer& opt,
                     const CosineAnnealingWarmRestarts& sched, const GradScaler& scaler, const State& s,
                     int64_t micro_batches_per_step, const std::string& config_yaml) {
  model::save_archive_atomic(path, [&](const std::string& tmp) {
    torch::serialize::OutputArchive a, m, o;
    net->save(m);
    opt.save(o);
    a.write("model", m);
    a.write("optimizer", o);
    a.write("scheduler_steps", torch::tensor(static_cast<int64_t>(sched.steps())));
    scaler.save(a);
    a.write("micro_batches_per_step", torch::tensor(micro_batches_per_step));
    a.write("next_epoch", torch::tensor(static_cast<int64_t>(s.next_epoch)));
    a.write("best_val", torch::tensor(s.best_val, torch::kFloat64));
    a.write("best_epoch", torch::tensor(static_cast<int64_t>(s.best_epoch)));
    a.write("since_best", torch::tensor(static_cast<int64_t>(s.since_best)));
    std::string snaps;
    for (const auto& p : s.snapshots) snaps += p + "\n";
    a.write("snapshots", c10::IValue(snaps));
    a.write("config", c10::IValue(config_yaml));
    a.write("hsure_version", c10::IValue(version_line()));
    a.save_to(tmp);
  });
}

int64_t read_int(torch::serialize::InputArchive& a, const std::string& key) {
  torch::Tensor t;
  a.read(key, t);
  return t.item<int64_t>();
}

template <std::size_t N>
void reduce_sums(Group& group, std::array<double, N>& sums, const std::string& what) {
  if (!group.distributed()) return;
  std::vector<torch::Tensor> t = {torch::tensor(std::vector<double>(sums.begin(), sums.end()), torch::kFloat64)};
  group.all_reduce_sum(t, what);
  for (std::size_t k = 0; k < N; ++k) sums[k] = t[0][k].item<double>();
}

// Batch norm normalises with each process's own micro-batch (as one process
// accumulating micro-batches does), but the running statistics must not
// depend on the process count: after each step they are set to what one
// process would hold after running all W x A micro-batches in replica order.
// The update x <- (1-m) x + m s is linear, so with q = (1-m)^A and x0 the
// value before the step, rank r's change D_r = x_r - q x0 enters the
// sequential result as x = q^W x0 + sum_r q^(W-1-r) D_r: one all-reduce.
class RunningStatsSync {
 public:
  RunningStatsSync(model::UNet& net, const Group& group, int accumulation)
      : W_(group.size()), accumulation_(accumulation) {
    if (!group.distributed()) return;
    std::vector<torch::Tensor> q, own, all;
    for (const auto& m : net->modules(false))
      if (auto* bn = m->as<torch::nn::BatchNorm2d>()) {
        HSURE_CHECK(bn->options.momentum().has_value() && bn->options.track_running_stats(),
                    "data-parallel training needs batch norm with a momentum");
        bns_.push_back(bn);
        const double qb = std::pow(1.0 - *bn->options.momentum(), accumulation);
        const auto full = [&](double v) {
          return torch::full({2 * bn->running_mean.numel()}, v, bn->running_mean.options().dtype(torch::kFloat64));
        };
        q.push_back(full(qb));
        own.push_back(full(std::pow(qb, W_ - 1 - group.rank())));
        all.push_back(full(std::pow(qb, W_)));
      }
    if (bns_.empty()) return;
    q_ = torch::cat(q);
    q_own_ = torch::cat(own);
    q_all_ = torch::cat(all);
  }
  void begin() {
    if (bns_.empty()) return;
    torch::NoGradGuard ng;
    x0_ = flat();
  }
  void finish(Group& group) {
    if (bns_.empty()) return;
    torch::NoGradGuard ng;
    std::vector<torch::Tensor> contribution = {(flat() - q_ * x0_) * q_own_};
    group.all_reduce_sum(contribution, "the batch-norm statistics reduction");
    const torch::Tensor x = q_all_ * x0_ + contribution[0];
    int64_t offset = 0;
    for (auto* bn : bns_) {
      for (torch::Tensor* t : {&bn->running_mean, &bn->running_var}) {
        t->copy_(x.narrow(0, offset, t->numel()).view_as(*t));
        offset += t->numel();
      }
      bn->num_batches_tracked.add_(static_cast<int64_t>(accumulation_) * (W_ - 1));
    }
  }

 private:
  torch::Tensor flat() const {
    std::vector<torch::Tensor> parts;
    for (auto* bn : bns_) {
      parts.push_back(bn->running_mean.to(torch::kFloat64));
      parts.push_back(bn->running_var.to(torch::kFloat64));
    }
    return torch::cat(parts);
  }
  int W_, accumulation_;
  std::vector<torch::nn::BatchNorm2dImpl*> bns_;  // empty for one process: nothing to do
  // Per running-statistic element: q, q^(W-1-r), q^W.
  torch::Tensor q_, q_own_, q_all_, x0_;
};

// The state of a run continued from its last checkpoint: network,
// optimiser, schedule, scaler and the epoch counters, refused when the
// checkpoint was made with another number of micro-batches per step.
State restore_checkpoint(const std::string& last, model::UNet& net, torch::optim::Optimizer& opt,
                         CosineAnnealingWarmRestarts& sched, GradScaler& scaler, int64_t micro_batches_per_step,
                         const Group& group) {
  check(fs::is_regular_file(last), "cannot resume: '" + last + "' does not exist" +
                                       (group.size() > 1 ? " on rank " + std::to_string(group.rank()) +
                                                               " (every rank reads it: put --out on a shared file "
                                                               "system)"
                                                         : std::string()));
  torch::serialize::InputArchive a, m, oa;
  try {
    a.load_from(last);
  } catch (const c10::Error& e) {
    throw Error("cannot resume from '" + last + "': it is truncated or not a checkpoint of ours (" +
                e.what_without_backtrace() + "); train afresh into another --out");
  }
  const int64_t saved = read_int(a, "micro_batches_per_step");
  check(saved == micro_batches_per_step,
        "cannot resume '" + last + "': it was trained with " + std::to_string(saved) +
            " micro-batches per step (processes x train.accumulation) but this run has " +
            std::to_string(group.size()) + " x " + std::to_string(micro_batches_per_step / group.size()) +
            "; keep the product, e.g. --set train.accumulation=" +
            std::to_string(std::max<int64_t>(1, saved / group.size())));
  a.read("model", m);
  net->load(m);
  a.read("optimizer", oa);
  opt.load(oa);
  sched.restore(static_cast<unsigned>(read_int(a, "scheduler_steps")));
  scaler.load(a);
  State st;
  torch::Tensor bv;
  st.next_epoch = static_cast<int>(read_int(a, "next_epoch"));
  a.read("best_val", bv);
  st.best_val = bv.item<double>();
  st.best_epoch = static_cast<int>(read_int(a, "best_epoch"));
  st.since_best = static_cast<int>(read_int(a, "since_best"));
  c10::IValue snaps;
  a.read("snapshots", snaps);
  std::string line;
  std::istringstream ss(snaps.toStringRef());
  while (std::getline(ss, line))
    if (!line.empty()) st.snapshots.push_back(line);
  return st;
}

// Every rank must train one configuration on one dataset split, from rank 0's weights.
void start_ranks_alike(model::UNet& net, Group& group, const std::string& config_yaml, int64_t train_images,
                       int64_t val_images) {
  if (group.distributed()) {
    std::uint64_t digest = 0;
    for (unsigned char ch : config_yaml) digest = mix64(digest ^ ch);
    const auto mine = torch::tensor({static_cast<int64_t>(digest), train_images, val_images}, torch::kInt64);
    std::vector<torch::Tensor> rank0 = {mine.clone()};
    group.broadcast(rank0, "the configuration check");
    check(torch::equal(rank0[0], mine),
          "rank " + std::to_string(group.rank()) + ": the configuration or the dataset differs from rank 0's (" +
              std::to_string(train_images) + " train / " + std::to_string(val_images) + " val images here, " +
              std::to_string(rank0[0][1].item<int64_t>()) + " / " + std::to_string(rank0[0][2].item<int64_t>()) +
              " on rank 0): start every rank with the same command line and dataset");
  }
  std::vector<torch::Tensor> state;
  for (const auto& p : net->parameters()) state.push_back(p.data());
  for (const auto& b : net->buffers()) state.push_back(b);
  group.broadcast(state, "the initial weight broadcast");
}

// metrics.jsonl and metrics.csv of a run, one line per epoch, flushed as
// written; a resumed run first drops the records after its checkpoint.
class MetricFiles {
 public:
  MetricFiles(const model::RunDirectory& dir, bool resume, int next_epoch) : jsonl_path_(dir.metrics_jsonl()) {
    if (resume) {
      keep_records_up_to(dir.metrics_jsonl(), next_epoch, false);
      keep_records_up_to(dir.metrics_csv(), next_epoch, true);
    }
    jsonl_.open(dir.metrics_jsonl(), resume ? std::ios::app : std::ios::trunc);
    const bool csv_new = !resume || !fs::exists(dir.metrics_csv());
    csv_.open(dir.metrics_csv(), resume ? std::ios::app : std::ios::trunc);
    if (csv_new)
      csv_ << "epoch,lr,beta,loss,mse,nll,val_loss,val_mse,val_nll,seconds,images_per_second,skipped_steps\n";
  }
  void write(const EpochRecord& r) {
    jsonl_ << r.to_json().dump() << "\n" << std::flush;
    csv_ << r.epoch << "," << r.lr << "," << r.beta << "," << r.loss << "," << r.mse << "," << r.nll << ","
         << r.val_loss << "," << r.val_mse << "," << r.val_nll << "," << r.seconds << "," << r.images_per_second << ","
         << r.skipped_steps << "\n"
         << std::flush;
    check(jsonl_.good() && csv_.good(), "writing " + jsonl_path_.string() + " failed (is the disk full?)");
  }

 private:
  fs::path jsonl_path_;
  std::ofstream jsonl_, csv_;
};

}  // namespace

std::string checkpoint_config(const std::string& path) {
  check(fs::is_regular_file(path), "checkpoint '" + path + "' does not exist: nothing to resume");
  try {
    torch::serialize::InputArchive a;
    a.load_from(path);
    c10::IValue v;
    a.read("config", v);
    return v.toStringRef();
  } catch (const c10::Error& e) {
    throw Error("cannot resume from '" + path + "': it is truncated or not a checkpoint of ours (" +
                e.what_without_backtrace() + "); train afresh into another --out");
  }
}

namespace {

// The data fit the configuration: checked before anything is built.
void check_data_fits(const TrainConfig& c, TrainData& train_data, TrainData& val_data) {
  const auto size = train_data.image_size();
  check(size == std::vector<int64_t>{c.input_size[0], c.input_size[1]} && val_data.image_size() == size,
        "the dataset's images are " + std::to_string(size[0]) + "x" + std::to_string(size[1]) +
            " (H x W) but data.input_size is " + std::to_string(c.input_size[0]) + "x" +
            std::to_string(c.input_size[1]) + ": use a configuration for this dataset or override data.input_size");
  check(train_data.size() > 0 && val_data.size() > 0, "training needs at least one training and one validation image");
  check(!c.flip_along_fringes || train_data.fringe_dim() == 2 || train_data.fringe_dim() == 3,
        "train.flip_along_fringes needs to know the fringe direction of the data, which this data source does not "
        "say: set it to false");
}

// The fields of run.json fixed for the whole run.
model::RunInfo run_info_for(const TrainConfig& c, const TrainOptions& o, int world, int accumulation,
                            Precision precision) {
  model::RunInfo info = o.run;
  info.kind = c.kind;
  info.width = c.width;
  info.depth = c.depth;
  info.dropout = c.dropout;
  info.logvar_min = c.loss.logvar_min;
  info.logvar_max = c.loss.logvar_max;
  info.input_size.assign(c.input_size.begin(), c.input_size.end());
  info.world_size = world;
  info.accumulation = accumulation;
  info.precision = model::to_string(precision);
  info.hsure_version = version();
  info.git_commit = git_commit();
  return info;
}

// What the epochs of one training run use, owned by train().
struct Run {
  const TrainConfig& c;
  const TrainOptions& o;
  TrainData& train_data;
  TrainData& val_data;
  Group& group;
  model::UNet& net;
  torch::optim::AdamW& opt;
  CosineAnnealingWarmRestarts& sched;
  GradScaler& scaler;
  GradBuckets& buckets;
  RunningStatsSync& bn_sync;
  torch::Device dev;
  Precision precision;
  bool channels_last;
  int world, rank, accumulation, replicas;
  int64_t images, per_replica, iters;  // training images; per replica; steps per epoch
  const model::RunDirectory& dir;
  std::string last, best;  // the checkpoints
  bool writer() const { return rank == 0; }
  torch::Tensor to_dev(const torch::Tensor& t) const {
    auto x = t.to(dev);
    return channels_last ? hsure::train::channels_last(x) : x;
  }
};

// [loss, mse, nll] per image over the validation split at this beta, over the whole group.
std::array<double, 3> validate(Run& r, double beta) {
  torch::NoGradGuard ng;
  r.net->eval();
  std::vector<int64_t> mine;
  for (int64_t k = r.rank; k < r.val_data.size(); k += r.world) mine.push_back(k);
  std::array<double, 4> sums{0, 0, 0, 0};  // [loss, mse, nll] weighted by images, and the image count
  for (std::size_t s = 0; s < mine.size(); s += r.c.batch_size) {
    const std::vector<int64_t> idx(mine.begin() + s, mine.begin() + std::min(mine.size(), s + r.c.batch_size));
    const Batch b = r.val_data.get(idx);
    torch::Tensor pred;
    {
      AutocastGuard ag(r.dev.type(), r.precision);
      pred = forward_trained(r.net, r.to_dev(b.input), r.c.logvar_lr_multiplier);
    }
    const LossTerms t = hsu_loss(pred, b.target.to(r.dev), b.mask.to(r.dev), r.c.loss, beta);
    sums[0] += t.loss.item<double>() * idx.size();
    sums[1] += t.mse.item<double>() * idx.size();
    sums[2] += t.nll.item<double>() * idx.size();
    sums[3] += idx.size();
  }
  reduce_sums(r.group, sums, "the validation reduction");
  return {sums[0] / sums[3], sums[1] / sums[3], sums[2] / sums[3]};
}

// One optimiser step: the micro-batches of step `it` (batches[k][it] for
// each of the accumulation's k), their gradients averaged over the group,
// clipped and applied; a step the scaler skips is counted in rec. Returns
// [loss, mse, nll] summed over the finite micro-batches, their count and
// the count of non-finite ones, over the group.
std::array<double, 5> train_step(Run& r, const std::vector<std::vector<std::vector<int64_t>>>& batches, int epoch,
                                 int64_t it, double beta, EpochRecord& rec) {
  const TrainConfig& c = r.c;
  r.opt.zero_grad();
  r.bn_sync.begin();
  std::array<double, 5> sums{0, 0, 0, 0, 0};
  for (int k = 0; k < r.accumulation; ++k) {
    const int replica = r.rank * r.accumulation + k;
    // Dropout masks from (seed, step, replica): the same whichever process runs the micro-batch.
    torch::manual_seed(
        mix64(c.seed ^ mix64(static_cast<std::uint64_t>((epoch * r.iters + it) * r.replicas + replica))));
    // The named scopes are what bench/train_bench --profile groups a
    // step's time by (free unless a profiler is on).
    Batch b;
    {
      RECORD_USER_SCOPE("hsure::data");
      b = r.train_data.get(batches[k][it]);
      if (c.flip_along_fringes) flip_along_fringes(b, r.train_data.fringe_dim());
    }
    torch::Tensor pred;
    {
      RECORD_USER_SCOPE("hsure::forward");
      AutocastGuard ag(r.dev.type(), r.precision);
      pred = forward_trained(r.net, r.to_dev(b.input), c.logvar_lr_multiplier);
    }
    LossTerms t;
    {
      RECORD_USER_SCOPE("hsure::loss");
      t = hsu_loss(pred, b.target.to(r.dev), b.mask.to(r.dev), c.loss, beta);
    }
    const double lv = t.loss.item<double>();
    if (std::isfinite(lv)) {
      sums[0] += lv;
      sums[1] += t.mse.item<double>();
      sums[2] += t.nll.item<double>();
      sums[3] += 1;
    } else {
      sums[4] += 1;
    }
    RECORD_USER_SCOPE("hsure::backward");
    r.scaler.scale(t.loss / r.accumulation).backward();
  }
  r.buckets.all_reduce_mean(r.group);
  r.bn_sync.finish(r.group);
  reduce_sums(r.group, sums, "the loss reduction");
  if (sums[4] > 0 && !r.scaler.enabled())
    throw Error("training diverged: the loss became inf/NaN at epoch " + std::to_string(epoch + 1) + ", step " +
                std::to_string(it + 1) + "; the last good checkpoint is kept in " + r.last + " (try a lower optim.lr)");
  RECORD_USER_SCOPE("hsure::optimizer");
  r.scaler.unscale(r.opt);
  if (!r.scaler.found_inf() && c.grad_clip_norm > 0)
    clip_gradients(r.net->parameters(), r.scaler.grad_norm(), c.grad_clip_norm);
  if (!r.scaler.step(r.opt, [&] { adamw_step(r.opt); })) ++rec.skipped_steps;
  r.scaler.update();
  r.sched.step();
  return sums;
}

// The steps of one epoch and its validation (judged at the final beta, so
// that epochs stay comparable through the warm-up): its record.
EpochRecord run_epoch(Run& r, int epoch, Progress& bar) {
  const TrainConfig& c = r.c;
  const auto t0 = std::chrono::steady_clock::now();
  const double beta = beta_at_epoch(c.loss, epoch);
  std::vector<std::vector<std::vector<int64_t>>> batches;  // [accumulation][step] -> images
  for (int k = 0; k < r.accumulation; ++k)
    batches.push_back(replica_batches(r.images, c.batch_size, c.seed, epoch, r.replicas, r.rank * r.accumulation + k));
  r.net->train();
  EpochRecord rec;
  rec.epoch = epoch + 1;
  rec.beta = beta;
  rec.lr = r.opt.param_groups()[0].options().get_lr();
  // [loss, mse, nll] summed over finite micro-batches, their count, the count of non-finite ones
  std::array<double, 5> epoch_sums{0, 0, 0, 0, 0};
  for (int64_t it = 0; it < r.iters; ++it) {
    const auto sums = train_step(r, batches, epoch, it, beta, rec);
    for (std::size_t k = 0; k < sums.size(); ++k) epoch_sums[k] += sums[k];
    bar.step(1, "epoch " + std::to_string(epoch + 1) + "/" + std::to_string(c.epochs) + " loss " +
                    std::to_string(sums[3] > 0 ? sums[0] / sums[3] : NAN));
  }
  check(rec.skipped_steps < r.iters, "training diverged: every step of epoch " + std::to_string(epoch + 1) +
                                         " had inf/NaN gradients; the last good checkpoint is kept in " + r.last);
  rec.loss = epoch_sums[0] / epoch_sums[3];
  rec.mse = epoch_sums[1] / epoch_sums[3];
  rec.nll = epoch_sums[2] / epoch_sums[3];
  const auto v = validate(r, c.loss.beta_max);
  rec.val_loss = v[0];
  rec.val_mse = v[1];
  rec.val_nll = v[2];
  rec.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  rec.images_per_second = static_cast<double>(r.per_replica * r.replicas) / rec.seconds;
  check(std::isfinite(rec.val_loss), "training diverged: the validation loss is not finite at epoch " +
                                         std::to_string(epoch + 1) + "; the last good checkpoint is kept in " + r.last);
  return rec;
}

// After an epoch (st.next_epoch already past it): its snapshot where
// train.snapshots lists it, the best validation loss so far, the last
// checkpoint and, where it improved, the best one.
void keep_epoch(Run& r, const EpochRecord& rec, State& st, const model::RunInfo& info) {
  if (std::find(r.c.snapshots.begin(), r.c.snapshots.end(), rec.epoch) != r.c.snapshots.end()) {
    const std::string name = model::RunDirectory::snapshot_name(rec.epoch);
    nlohmann::json sm = info.setup_json();
    sm["epoch"] = rec.epoch;
    if (r.writer()) save_folded_snapshot(r.dir.file(name).string(), r.net, sm, r.c.logvar_lr_multiplier);
    st.snapshots.push_back(name);
  }
  const bool improved = rec.val_loss < st.best_val;
  if (improved) {
    st.best_val = rec.val_loss;
    st.best_epoch = rec.epoch;
    st.since_best = 0;
  } else {
    ++st.since_best;
  }
  if (!r.writer()) return;
  save_checkpoint(r.last, r.net, r.opt, r.sched, r.scaler, st, r.replicas, r.o.config_yaml);
  if (improved) {
    AtomicOutput copy(r.best);
    std::error_code ec;
    fs::copy_file(r.last, copy.tmp(), ec);
    check(!ec, "cannot write '" + r.best + "': " + ec.message());
    copy.commit();
  }
}

}  // namespace

TrainResult train(const TrainConfig& c, TrainData& train_data, TrainData& val_data, const TrainOptions& o) {
  c.Check();
  check_data_fits(c, train_data, val_data);
  Group single;
  Group& group = o.group ? *o.group : single;
  const int world = group.size(), rank = group.rank(), A = c.accumulation, replicas = world * A;
  const bool writer = rank == 0;
  auto log = [&](const std::string& line) {
    if (writer) o.log(line);
  };
  const torch::Device dev = o.device;
  const Precision precision = resolve_precision(dev.is_cuda() ? c.precision_cuda : c.precision_cpu, dev.type());
  const bool channels_last = c.channels_last && dev.is_cpu();

  torch::manual_seed(c.seed);
  model::UNet net = build(c);
  net->to(dev);
  torch::optim::AdamW opt(net->parameters(), torch::optim::AdamWOptions(c.lr).weight_decay(c.weight_decay));
  const int64_t n = train_data.size(), per_replica = (n + replicas - 1) / replicas,
                iters = (per_replica + c.batch_size - 1) / c.batch_size;
  check(n >= replicas, "the training split has " + std::to_string(n) + " images, fewer than the " +
                           std::to_string(replicas) + " micro-batches of a step (processes x train.accumulation)");
  CosineAnnealingWarmRestarts sched(opt, c.T_0, c.T_mult, c.eta_min, iters, c.first_cycle_epochs, c.restart_lr_scale);
  GradScaler scaler(dev.is_cuda() && precision == Precision::Fp16);

  const model::RunDirectory dir(o.out_dir);
  const std::string last = dir.last_checkpoint().string(), best = dir.best_checkpoint().string();
  State st;
  if (model::emulated_bf16(precision, dev.type()))
    log("warning: this CPU has no native bf16 arithmetic: bf16 autocast is emulated, slower than fp32 "
        "(precision.cpu: auto chooses fp32 here)");
  if (o.resume) {
    st = restore_checkpoint(last, net, opt, sched, scaler, replicas, group);
    log("resumed from " + last + " at epoch " + std::to_string(st.next_epoch + 1));
  }
  start_ranks_alike(net, group, o.config_yaml, n, val_data.size());
  if (channels_last) to_channels_last(net);
  GradBuckets buckets(net->parameters());
  RunningStatsSync bn_sync(net, group, A);

  std::optional<MetricFiles> metrics;
  if (writer) {
    dir.create();
    write_file_atomic(dir.config_yaml().string(), o.config_yaml);
    metrics.emplace(dir, o.resume, st.next_epoch);
  }
  model::RunInfo info = run_info_for(c, o, world, A, precision);
  auto write_run_json = [&](const std::string& status) {
    if (!writer) return;
    info.status = status;
    info.snapshots = st.snapshots;
    info.best_epoch = st.best_epoch;
    info.best_val = std::isfinite(st.best_val) ? std::optional<double>(st.best_val) : std::nullopt;
    info.epochs_run = st.next_epoch;
    dir.write_info(info);
  };
  write_run_json("running");

  Run r{c,      o,        train_data, val_data,    group,     net,           opt,   sched,
        scaler, buckets,  bn_sync,    dev,         precision, channels_last, world, rank,
        A,      replicas, n,          per_replica, iters,     dir,           last,  best};
  TrainResult result;
  result.status = "completed";
  Progress bar("train", static_cast<long>((c.epochs - st.next_epoch) * iters), o.progress && writer);
  for (int epoch = st.next_epoch; epoch < c.epochs; ++epoch) {
    const EpochRecord rec = run_epoch(r, epoch, bar);
    if (metrics) metrics->write(rec);
    log("epoch " + std::to_string(rec.epoch) + ": loss " + std::to_string(rec.loss) + " (mse " +
        std::to_string(rec.mse) + ", nll " + std::to_string(rec.nll) + "), val " + std::to_string(rec.val_loss) +
        " (mse " + std::to_string(rec.val_mse) + "), lr " + std::to_string(rec.lr) + ", beta " +
        std::to_string(rec.beta) + ", " + std::to_string(rec.images_per_second) + " img/s");
    result.history.push_back(rec);
    st.next_epoch = epoch + 1;
    keep_epoch(r, rec, st, info);
    write_run_json("running");
    if (st.since_best >= c.early_stopping_patience) {
      result.status = "early_stopped";
      log("early stopping: no validation improvement for " + std::to_string(st.since_best) + " epochs");
      break;
    }
  }
  bar.finish();
  result.epochs_run = st.next_epoch;
  result.best_epoch = st.best_epoch;
  result.best_val = st.best_val;
  result.snapshots = st.snapshots;
  write_run_json(result.status);
  return result;
}

}  // namespace hsure::train
