// hsure-train: one network for one fringe frequency.
#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>

#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <iostream>
#include <thread>

#include "data/torch_dataset.h"
#include "model/run_directory.h"
#include "train/train_config.h"
#include "util/atomic_file.h"
#include "util/cli_options.h"
#include "util/error.h"
#include "util/main_guard.h"
#include "util/version.h"

namespace {

// The HDF5 dataset seen through the trainer's data interface. A split is
// kept in memory after its first read where all of it fits in what is left
// of `budget_bytes` (shared by the splits of this process): reading four
// examples from the file took 11% of a width-16 step at 128 x 128. The
// batches are stacked copies, so a flip of one never reaches the kept
// examples.
class H5Data : public hsure::train::TrainData {
 public:
  H5Data(const std::string& path, const std::string& freq, hsure::data::Split split, int64_t& budget_bytes)
      : ds_(path, freq, split), split_(split), budget_(budget_bytes) {}
  int64_t size() const override { return static_cast<int64_t>(*ds_.size()); }
  std::vector<int64_t> image_size() const override { return {ds_.info().size.height, ds_.info().size.width}; }
  int64_t fringe_dim() const override { return ds_.info().fringes.axis == hsure::fpp::PhaseAxis::Rows ? 3 : 2; }
  hsure::train::Batch get(const std::vector<int64_t>& indices) override {
    std::vector<hsure::data::FringeExample> ex;
    for (auto i : indices) ex.push_back(example(static_cast<std::size_t>(i)));
    const auto b = hsure::data::collate(ex);
    return {b.input, b.target, b.mask};
  }

 private:
  hsure::data::FringeExample example(std::size_t i) {
    if (!kept_.empty() && kept_[i].input.defined()) return kept_[i];
    auto e = ds_.get(i);
    if (!decided_) {
      decided_ = true;
      const int64_t bytes = size() * (e.input.nbytes() + e.target.nbytes() + e.mask.nbytes());
      const char* name = split_ == hsure::data::kTrain ? "train" : "validation";
      if (bytes <= budget_) {
        budget_ -= bytes;
        kept_.resize(static_cast<std::size_t>(size()));
        spdlog::info("keeping the {} split in memory after its first read ({} MB)", name, bytes >> 20);
      } else {
        spdlog::info(
            "reading the {} split from the file for every batch: its {} MB exceed data.cache_mb's budget "
            "({} MB left)",
            name, bytes >> 20, budget_ >> 20);
      }
    }
    if (!kept_.empty()) kept_[i] = e;
    return e;
  }

  hsure::data::FringeDataset ds_;
  hsure::data::Split split_;
  int64_t& budget_;
  bool decided_ = false;
  std::vector<hsure::data::FringeExample> kept_;
};

// data.cache_mb in bytes; -1: a quarter of the memory free now, shared by
// this node's processes.
int64_t cache_budget_bytes(int64_t cache_mb, int local_processes) {
  if (cache_mb >= 0) return cache_mb << 20;
  const long pages = ::sysconf(_SC_AVPHYS_PAGES), page = ::sysconf(_SC_PAGESIZE);
  return pages > 0 && page > 0 ? static_cast<int64_t>(pages) * page / 4 / std::max(1, local_processes) : 0;
}

}  // namespace

int main(int argc, char** argv) {
  // The command line's definition and parsing too run inside guarded_main:
  // nothing a tool does can end it through std::terminate.
  return hsure::guarded_main([&] {
    CLI::App app{"HSURE training: one HSU-Net (or baseline) per fringe frequency"};
    hsure::cli::add_version(app);
    std::string config_path, data, freq, out, device = "auto";
    std::vector<std::string> overrides;
    int threads = 0;
    double dist_timeout_s = 300;
    bool resume = false, quiet = false, print_config = false;
    app.add_option("--config", config_path, "training configuration (configs/*.yaml)")->check(CLI::ExistingFile);
    app.add_option("--data", data, "dataset (.h5)")->required()->check(CLI::ExistingFile);
    app.add_option("--freq", freq, "fringe frequency to learn: high, mid or low")->required();
    app.add_option("--out", out, "run directory")->required();
    hsure::cli::add_device(app, device);
    hsure::cli::add_threads(app, threads, "the cores divided among this node's processes");
    app.add_option("--dist-timeout", dist_timeout_s,
                   "seconds a rank waits for the others (rendezvous, each collective) before failing")
        ->check(CLI::PositiveNumber);
    hsure::cli::add_overrides(app, overrides, "override a configuration value, e.g. --set train.epochs=10");
    app.add_flag("--resume", resume, "continue the run in --out from checkpoints/last.pt");
    hsure::cli::add_quiet(app, quiet);
    app.add_flag("--print-config", print_config,
                 "print the effective configuration (--config, its per_frequency section for --freq, then --set) "
                 "as the run's config.yaml would hold it, and exit without training");
    CLI11_PARSE(app, argc, argv);
    if (print_config) {
      // What a run of these arguments would write to its config.yaml: scripts
      // compare the two to tell whether a finished run is of today's settings.
      hsure::check(!resume, "--print-config prints a new run's configuration; a resumed run's is its config.yaml");
      hsure::check(!config_path.empty(), "--print-config needs --config");
      std::cout << hsure::train::to_yaml(hsure::train::load_train_config(config_path, overrides, freq));
      return 0;
    }

    const auto env = hsure::train::DistEnv::from_environment();
    auto console = std::make_shared<spdlog::sinks::stderr_color_sink_mt>();
    auto logger = std::make_shared<spdlog::logger>("train", console);
    // Every record reaches the disk when it is logged, so that the log of a
    // killed run is complete up to its last line.
    logger->flush_on(spdlog::level::info);
    if (env.distributed()) {
      logger->set_pattern("[%Y-%m-%d %H:%M:%S.%e] [rank " + std::to_string(env.rank) + "] [%l] %v");
      if (env.rank != 0) logger->set_level(spdlog::level::warn);
    }
    spdlog::set_default_logger(logger);
    const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    torch::set_num_threads(threads > 0 ? threads : std::max(1, cores / env.local_world_size));
    hsure::check_output_is_not_an_input(out, {data, config_path});
    const hsure::model::RunDirectory run_dir(out);
    hsure::check(resume || !std::filesystem::exists(run_dir.last_checkpoint()),
                 "'" + out +
                     "' already holds a run (checkpoints/last.pt): continue it with --resume, or choose another "
                     "--out");
    hsure::train::TrainConfig config;
    if (resume) {
      // What may change when a run continues: its length and snapshots, and
      // the split of a step into micro-batches (checked against the
      // checkpoint). The network and the objective are the checkpoint's.
      for (const auto& o : overrides) {
        const std::string key = o.substr(0, o.find('='));
        hsure::check(key == "train.epochs" || key == "train.snapshots" || key == "train.early_stopping_patience" ||
                         key == "train.accumulation",
                     "--set " + o + " with --resume: a run's " + key +
                         " is its checkpoint's; only train.epochs, train.snapshots, train.early_stopping_patience "
                         "and train.accumulation may change on --resume (start a new run for the rest)");
      }
      // The run's own configuration; --set may still change e.g. train.epochs.
      const std::string last = run_dir.last_checkpoint().string();
      config = hsure::train::parse_train_config(hsure::train::checkpoint_config(last), last, overrides);
    } else {
      hsure::check(!config_path.empty(), "--config is required unless --resume is given");
      config = hsure::train::load_train_config(config_path, overrides, freq);
    }
    torch::Device dev = torch::kCPU;
    if (device == "cuda" || (device == "auto" && torch::cuda::is_available())) {
      hsure::check(torch::cuda::is_available(), "--device cuda: this LibTorch build sees no CUDA device");
      const int gpus = static_cast<int>(torch::cuda::device_count());
      hsure::check(env.local_rank < gpus, "local rank " + std::to_string(env.local_rank) + " has no GPU of its own (" +
                                              std::to_string(gpus) + " visible): start one process per GPU");
      dev = torch::Device(torch::kCUDA, static_cast<c10::DeviceIndex>(env.local_rank));
    }
    int64_t cache_budget = cache_budget_bytes(config.cache_mb, env.local_world_size);
    H5Data train_data(data, freq, hsure::data::kTrain, cache_budget),
        val_data(data, freq, hsure::data::kVal, cache_budget);
    // Rank 0 writes the run directory and its log (appended to on --resume),
    // only once the configuration and the data have been accepted: a run
    // refused for a bad configuration leaves no directory behind.
    hsure::RunLock run_lock;
    if (env.rank == 0) {
      run_dir.create();
      run_lock = run_dir.lock();
      logger->sinks().push_back(std::make_shared<spdlog::sinks::basic_file_sink_mt>(run_dir.log().string(), !resume));
    }
    std::unique_ptr<hsure::train::Group> group;
    if (env.distributed()) {
      spdlog::info("joining a {}-process group via {} at {}:{} ({} s timeout)", env.world_size, env.launcher,
                   env.master_addr, env.master_port, dist_timeout_s);
      group = std::make_unique<hsure::train::Group>(
          env, dev, std::chrono::milliseconds(static_cast<int64_t>(dist_timeout_s * 1000)));
    }
    hsure::train::TrainOptions o;
    o.out_dir = out;
    o.device = dev;
    o.config_yaml = hsure::train::to_yaml(config);
    o.run.frequency = freq;
    o.run.dataset = std::filesystem::absolute(data).string();
    o.run.device = dev.str();
    o.run.threads = torch::get_num_threads();
    o.run.launcher = env.launcher;
    o.resume = resume;
    o.group = group.get();
    o.progress = !quiet;
    o.log = [](const std::string& s) { spdlog::info("{}", s); };
    spdlog::info(
        "training {} ({} x {}, depth {}) on the {} frequency of {}: {} train / {} val images, device {}, "
        "{} process(es) x {} micro-batch(es) of {} per step",
        config.kind, config.width, config.input_size[1], config.depth, freq, data, train_data.size(), val_data.size(),
        dev.str(), env.world_size, config.accumulation, config.batch_size);
    const auto r = hsure::train::train(config, train_data, val_data, o);
    spdlog::info("{} after {} epochs; best validation loss {:.6g} at epoch {}; {} snapshots in {}/snapshots", r.status,
                 r.epochs_run, r.best_val, r.best_epoch, r.snapshots.size(), out);
    return 0;
  });
}
