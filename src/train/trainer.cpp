#include "train/trainer.h"

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <sstream>

#include "train/scheduler.h"
#include "util/error.h"
#include "util/progress.h"

namespace fs = std::filesystem;

namespace hsure::train {

void TrainConfig::Check() const {
  check(kind == "hsunet" || kind == "unet", "model.kind must be hsunet or unet, got '" + kind + "'");
  check(width >= 1 && depth >= 1 && dropout >= 0 && dropout < 1, "model.width, model.depth >= 1 and 0 <= model.dropout < 1");
  check(upsample == "pixel_shuffle" || upsample == "transposed", "model.upsample must be pixel_shuffle or transposed");
  loss.Check();
  check(lr > 0 && weight_decay >= 0 && grad_clip_norm >= 0, "optim.lr > 0, optim.weight_decay >= 0, optim.grad_clip_norm >= 0");
  check(T_0 >= 1 && T_mult >= 1 && eta_min >= 0, "schedule.T_0 >= 1, schedule.T_mult >= 1, schedule.eta_min >= 0");
  check(epochs >= 1 && batch_size >= 1 && early_stopping_patience >= 1,
        "train.epochs, train.batch_size and train.early_stopping_patience must be >= 1");
  for (int s : snapshots) check(s >= 1, "train.snapshots are 1-based epoch numbers");
  parse_precision(precision_cpu);
  parse_precision(precision_cuda);
  check(precision_cpu != "fp16", "precision.cpu: fp16 autocast is not supported on CPUs, use bf16 or fp32");
  check(input_size.size() == 2 && input_size[0] > 0 && input_size[1] > 0, "data.input_size must be [height, width]");
}

nlohmann::json EpochRecord::to_json() const {
  return {{"epoch", epoch},     {"lr", lr},           {"beta", beta},       {"loss", loss},
          {"mse", mse},         {"nll", nll},         {"val_loss", val_loss}, {"val_mse", val_mse},
          {"val_nll", val_nll}, {"seconds", seconds}, {"images_per_second", images_per_second},
          {"skipped_steps", skipped_steps}};
}

std::vector<int64_t> epoch_order(int64_t n, std::uint64_t seed, int epoch) {
  std::vector<int64_t> order(n);
  for (int64_t i = 0; i < n; ++i) order[i] = i;
  std::mt19937_64 rng(seed * 0x9e3779b97f4a7c15ULL + static_cast<std::uint64_t>(epoch) + 1);
  for (int64_t i = n - 1; i > 0; --i)
    std::swap(order[i], order[std::uniform_int_distribution<int64_t>(0, i)(rng)]);
  return order;
}

namespace {

void atomic_save(const std::function<void(const std::string&)>& save, const std::string& path) {
  fs::create_directories(fs::path(path).parent_path());
  const std::string tmp = path + ".partial";
  save(tmp);
  fs::rename(tmp, path);
}

model::UNet build(const TrainConfig& c) {
  model::UNet net = model::make_network(c.kind, c.width, c.depth, c.dropout);
  if (c.upsample == "transposed") net->set_upsample(model::UpsampleMode::Transposed);
  return net;
}

void to_channels_last(model::UNet& net) {
  torch::NoGradGuard ng;
  for (auto& p : net->parameters())
    if (p.dim() == 4) p.set_data(p.contiguous(at::MemoryFormat::ChannelsLast));
}

struct State {
  int next_epoch = 0;
  double best_val = std::numeric_limits<double>::infinity();
  int best_epoch = 0, since_best = 0;
  std::vector<std::string> snapshots;
};

void save_checkpoint(const std::string& path, model::UNet& net, torch::optim::Optimizer& opt,
                     const CosineAnnealingWarmRestarts& sched, const GradScaler& scaler, const State& s,
                     const std::string& config_yaml) {
  atomic_save(
      [&](const std::string& tmp) {
        torch::serialize::OutputArchive a, m, o;
        net->save(m);
        opt.save(o);
        a.write("model", m);
        a.write("optimizer", o);
        a.write("scheduler_steps", torch::tensor(static_cast<int64_t>(sched.steps())));
        scaler.save(a);
        a.write("rng_state", at::detail::getDefaultCPUGenerator().get_state());
        a.write("next_epoch", torch::tensor(static_cast<int64_t>(s.next_epoch)));
        a.write("best_val", torch::tensor(s.best_val, torch::kFloat64));
        a.write("best_epoch", torch::tensor(static_cast<int64_t>(s.best_epoch)));
        a.write("since_best", torch::tensor(static_cast<int64_t>(s.since_best)));
        std::string snaps;
        for (const auto& p : s.snapshots) snaps += p + "\n";
        a.write("snapshots", c10::IValue(snaps));
        a.write("config", c10::IValue(config_yaml));
        a.save_to(tmp);
      },
      path);
}

int64_t read_int(torch::serialize::InputArchive& a, const std::string& key) {
  torch::Tensor t;
  a.read(key, t);
  return t.item<int64_t>();
}

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / v.size();
}

}  // namespace

void save_snapshot(const std::string& path, model::UNet& net, const nlohmann::json& meta) {
  atomic_save(
      [&](const std::string& tmp) {
        torch::serialize::OutputArchive a, m;
        net->save(m);
        a.write("model", m);
        a.write("meta", c10::IValue(meta.dump()));
        a.save_to(tmp);
      },
      path);
}

Snapshot load_snapshot(const std::string& path, torch::Device device) {
  check(fs::is_regular_file(path), "snapshot '" + path + "' does not exist");
  Snapshot s;
  try {
    torch::serialize::InputArchive a, m;
    a.load_from(path);
    c10::IValue meta;
    a.read("meta", meta);
    s.meta = nlohmann::json::parse(meta.toStringRef());
    s.net = model::make_network(s.meta.at("kind"), s.meta.at("width"), s.meta.at("depth"), s.meta.at("dropout"));
    a.read("model", m);
    s.net->load(m);
  } catch (const c10::Error& e) {
    throw Error("cannot read snapshot '" + path + "': " + e.what_without_backtrace());
  } catch (const nlohmann::json::exception& e) {
    throw Error("snapshot '" + path + "' has malformed metadata: " + e.what());
  }
  s.net->to(device);
  s.net->eval();
  return s;
}

std::string checkpoint_config(const std::string& path) {
  check(fs::is_regular_file(path), "checkpoint '" + path + "' does not exist: nothing to resume");
  torch::serialize::InputArchive a;
  a.load_from(path);
  c10::IValue v;
  a.read("config", v);
  return v.toStringRef();
}

TrainResult train(const TrainConfig& c, TrainData& train_data, TrainData& val_data, const TrainOptions& o) {
  c.Check();
  const auto size = train_data.image_size();
  check(size == std::vector<int64_t>{c.input_size[0], c.input_size[1]} && val_data.image_size() == size,
        "the dataset's images are " + std::to_string(size[0]) + "x" + std::to_string(size[1]) +
            " (H x W) but data.input_size is " + std::to_string(c.input_size[0]) + "x" + std::to_string(c.input_size[1]) +
            ": use a configuration for this dataset or override data.input_size");
  check(train_data.size() > 0 && val_data.size() > 0, "training needs at least one training and one validation image");
  const torch::Device dev = o.device;
  const Precision precision = parse_precision(dev.is_cuda() ? c.precision_cuda : c.precision_cpu);
  const bool channels_last = c.channels_last && dev.is_cpu();

  torch::manual_seed(c.seed);
  model::UNet net = build(c);
  net->to(dev);
  if (channels_last) to_channels_last(net);
  torch::optim::AdamW opt(net->parameters(), torch::optim::AdamWOptions(c.lr).weight_decay(c.weight_decay));
  const int64_t n = train_data.size(), iters = (n + c.batch_size - 1) / c.batch_size;
  CosineAnnealingWarmRestarts sched(opt, c.T_0, c.T_mult, c.eta_min, iters);
  GradScaler scaler(dev.is_cuda() && precision == Precision::Fp16);

  const fs::path out(o.out_dir);
  const std::string last = (out / "checkpoints" / "last.pt").string(), best = (out / "checkpoints" / "best.pt").string();
  State st;
  if (o.resume) {
    check(fs::is_regular_file(last), "cannot resume: '" + last + "' does not exist");
    torch::serialize::InputArchive a, m, oa;
    a.load_from(last);
    a.read("model", m);
    net->load(m);
    if (channels_last) to_channels_last(net);
    a.read("optimizer", oa);
    opt.load(oa);
    sched.restore(static_cast<unsigned>(read_int(a, "scheduler_steps")));
    scaler.load(a);
    torch::Tensor rng, bv;
    a.read("rng_state", rng);
    at::Generator gen = at::detail::getDefaultCPUGenerator();
    gen.set_state(rng);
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
    o.log("resumed from " + last + " at epoch " + std::to_string(st.next_epoch + 1));
  }
  fs::create_directories(out / "snapshots");
  {
    std::ofstream(out / "config.yaml") << o.config_yaml;
  }
  std::ofstream jsonl(out / "metrics.jsonl", o.resume ? std::ios::app : std::ios::trunc);
  const bool csv_new = !o.resume || !fs::exists(out / "metrics.csv");
  std::ofstream csv(out / "metrics.csv", o.resume ? std::ios::app : std::ios::trunc);
  if (csv_new) csv << "epoch,lr,beta,loss,mse,nll,val_loss,val_mse,val_nll,seconds,images_per_second,skipped_steps\n";

  nlohmann::json meta = o.run_meta;
  meta.update({{"kind", c.kind}, {"width", c.width}, {"depth", c.depth}, {"dropout", c.dropout},
               {"logvar_min", c.loss.logvar_min}, {"logvar_max", c.loss.logvar_max},
               {"input_size", c.input_size}});
  auto write_run_json = [&](const std::string& status) {
    nlohmann::json j = meta;
    j["status"] = status;
    j["snapshots"] = st.snapshots;
    j["best_epoch"] = st.best_epoch;
    j["best_val"] = std::isfinite(st.best_val) ? nlohmann::json(st.best_val) : nlohmann::json(nullptr);
    j["epochs_run"] = st.next_epoch;
    std::ofstream tmp(out / "run.json.partial");
    tmp << j.dump(2) << "\n";
    tmp.close();
    fs::rename(out / "run.json.partial", out / "run.json");
  };
  write_run_json("running");

  auto to_dev = [&](const torch::Tensor& t) {
    auto x = t.to(dev);
    return channels_last ? x.contiguous(at::MemoryFormat::ChannelsLast) : x;
  };
  auto validate = [&](double beta) {
    torch::NoGradGuard ng;
    net->eval();
    std::vector<double> loss, mse, nll;
    for (int64_t s = 0; s < val_data.size(); s += c.batch_size) {
      std::vector<int64_t> idx;
      for (int64_t k = s; k < std::min(val_data.size(), s + c.batch_size); ++k) idx.push_back(k);
      const Batch b = val_data.get(idx);
      torch::Tensor pred;
      {
        AutocastGuard ag(dev.type(), precision);
        pred = net->forward(to_dev(b.input));
      }
      const LossTerms t = hsu_loss(pred, b.target.to(dev), b.mask.to(dev), c.loss, beta);
      loss.push_back(t.loss.item<double>() * idx.size());
      mse.push_back(t.mse.item<double>() * idx.size());
      nll.push_back(t.nll.item<double>() * idx.size());
    }
    const double total = static_cast<double>(val_data.size()) / loss.size();
    return std::array<double, 3>{mean(loss) / total, mean(mse) / total, mean(nll) / total};
  };

  TrainResult result;
  result.status = "completed";
  const std::set<int> snapshot_epochs(c.snapshots.begin(), c.snapshots.end());
  Progress bar("train", static_cast<long>((c.epochs - st.next_epoch) * iters), o.progress);
  for (int epoch = st.next_epoch; epoch < c.epochs; ++epoch) {
    const auto t0 = std::chrono::steady_clock::now();
    const double beta = beta_at_epoch(c.loss, epoch);
    const auto order = epoch_order(n, c.seed, epoch);
    net->train();
    EpochRecord rec;
    rec.epoch = epoch + 1;
    rec.beta = beta;
    rec.lr = opt.param_groups()[0].options().get_lr();
    std::vector<double> losses, mses, nlls;
    for (int64_t it = 0; it < iters; ++it) {
      std::vector<int64_t> idx(order.begin() + it * c.batch_size,
                               order.begin() + std::min<int64_t>(n, (it + 1) * c.batch_size));
      const Batch b = train_data.get(idx);
      opt.zero_grad();
      torch::Tensor pred;
      {
        AutocastGuard ag(dev.type(), precision);
        pred = net->forward(to_dev(b.input));
      }
      const LossTerms t = hsu_loss(pred, b.target.to(dev), b.mask.to(dev), c.loss, beta);
      const double lv = t.loss.item<double>();
      if (!std::isfinite(lv) && !scaler.enabled())
        throw Error("training diverged: the loss became " + std::to_string(lv) + " at epoch " +
                    std::to_string(epoch + 1) + ", step " + std::to_string(it + 1) +
                    "; the last good checkpoint is kept in " + last + " (try a lower optim.lr)");
      scaler.scale(t.loss).backward();
      scaler.unscale(opt);
      if (!scaler.found_inf() && c.grad_clip_norm > 0) torch::nn::utils::clip_grad_norm_(net->parameters(), c.grad_clip_norm);
      if (!scaler.step(opt)) ++rec.skipped_steps;
      scaler.update();
      sched.step();
      if (std::isfinite(lv)) {
        losses.push_back(lv);
        mses.push_back(t.mse.item<double>());
        nlls.push_back(t.nll.item<double>());
      }
      bar.step(1, "epoch " + std::to_string(epoch + 1) + "/" + std::to_string(c.epochs) + " loss " + std::to_string(lv));
    }
    check(rec.skipped_steps < iters, "training diverged: every step of epoch " + std::to_string(epoch + 1) +
                                         " had inf/NaN gradients; the last good checkpoint is kept in " + last);
    rec.loss = mean(losses);
    rec.mse = mean(mses);
    rec.nll = mean(nlls);
    // Validation is judged at the final beta, so epochs stay comparable through the warm-up.
    const auto v = validate(c.loss.beta_max);
    rec.val_loss = v[0];
    rec.val_mse = v[1];
    rec.val_nll = v[2];
    rec.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    rec.images_per_second = n / rec.seconds;
    check(std::isfinite(rec.val_loss), "training diverged: the validation loss is not finite at epoch " +
                                           std::to_string(epoch + 1) + "; the last good checkpoint is kept in " + last);
    jsonl << rec.to_json().dump() << "\n" << std::flush;
    csv << rec.epoch << "," << rec.lr << "," << rec.beta << "," << rec.loss << "," << rec.mse << "," << rec.nll << ","
        << rec.val_loss << "," << rec.val_mse << "," << rec.val_nll << "," << rec.seconds << ","
        << rec.images_per_second << "," << rec.skipped_steps << "\n"
        << std::flush;
    o.log("epoch " + std::to_string(rec.epoch) + ": loss " + std::to_string(rec.loss) + " (mse " +
          std::to_string(rec.mse) + ", nll " + std::to_string(rec.nll) + "), val " + std::to_string(rec.val_loss) +
          " (mse " + std::to_string(rec.val_mse) + "), lr " + std::to_string(rec.lr) + ", beta " +
          std::to_string(beta) + ", " + std::to_string(rec.images_per_second) + " img/s");
    result.history.push_back(rec);

    st.next_epoch = epoch + 1;
    if (snapshot_epochs.count(epoch + 1)) {
      char name[32];
      std::snprintf(name, sizeof name, "epoch_%04d.pt", epoch + 1);
      nlohmann::json sm = meta;
      sm["epoch"] = epoch + 1;
      save_snapshot((out / "snapshots" / name).string(), net, sm);
      st.snapshots.push_back(std::string("snapshots/") + name);
    }
    const bool improved = rec.val_loss < st.best_val;
    if (improved) {
      st.best_val = rec.val_loss;
      st.best_epoch = epoch + 1;
      st.since_best = 0;
    } else {
      ++st.since_best;
    }
    save_checkpoint(last, net, opt, sched, scaler, st, o.config_yaml);
    if (improved) fs::copy_file(last, best, fs::copy_options::overwrite_existing);
    write_run_json("running");
    if (st.since_best >= c.early_stopping_patience) {
      result.status = "early_stopped";
      o.log("early stopping: no validation improvement for " + std::to_string(st.since_best) + " epochs");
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
