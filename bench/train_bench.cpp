// Training throughput of our trainer (the real train() loop) on random data:
//   train_bench --width W --size S --batch B --steps N --precision fp32|bf16
//               [--transposed] [--no-channels-last] [--threads T]
// prints {"ms_per_step": ...}, measured over the second of two epochs of N
// steps (the first warms up oneDNN's kernels). With --profile, also where a
// step's time goes: LibTorch's profiler over both epochs, each operator's
// own time (its children's taken out) grouped by the trainer's scopes
// (hsure::data, forward, loss, backward, optimizer) and, inside forward and
// backward, by operator: convolutions, batch norm, dropout, the rest
// (element-wise ops, pooling, copies). The profiler's own cost inflates the
// total; the shares are what to read. The 30 costliest operators (scope and
// name) come beside the groups.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <sys/resource.h>
#include <unistd.h>

#include <filesystem>
#include <iostream>
#include <thread>

#include <torch/csrc/autograd/profiler_legacy.h>

#include <map>
#include <regex>

#include "conv_probe.h"
#include "train/trainer.h"
#include "util/cli_options.h"
#include "util/malloc_tuning.h"
#include "util/version.h"

namespace {
class RandomData : public hsure::train::TrainData {
 public:
  RandomData(int64_t n, int64_t size) : n_(n), size_(size) {
    x_ = torch::rand({1, 1, size, size});
    t_ = torch::randn({1, 2, size, size}) * 0.2;
    m_ = torch::ones({1, 1, size, size});
  }
  int64_t size() const override { return n_; }
  std::vector<int64_t> image_size() const override { return {size_, size_}; }
  hsure::train::Batch get(const std::vector<int64_t>& idx) override {
    const int64_t b = static_cast<int64_t>(idx.size());
    return {x_.expand({b, 1, size_, size_}).clone(), t_.expand({b, 2, size_, size_}).clone(),
            m_.expand({b, 1, size_, size_}).clone()};
  }

 private:
  int64_t n_, size_;
  torch::Tensor x_, t_, m_;
};
// Each operator's own time (ms) grouped as described above, per step.
nlohmann::json profile_categories(const torch::autograd::profiler::thread_event_lists& lists, int steps) {
  using torch::autograd::profiler::EventKind;
  std::map<std::string, double> ms, op_ms;
  const std::regex conv("conv|mkldnn"), bn("batch_norm"), dropout("dropout|bernoulli");
  auto category = [&](const std::string& scope, const std::string& op) -> std::string {
    if (scope.empty()) return "other (outside the step: validation, records, schedule)";
    if (scope == "hsure::data" || scope == "hsure::loss" || scope == "hsure::optimizer") return scope.substr(7);
    const std::string pass = scope.substr(7);
    if (std::regex_search(op, conv)) return pass + ": convolutions";
    if (std::regex_search(op, bn)) return pass + ": batch norm";
    if (std::regex_search(op, dropout)) return pass + ": dropout";
    return pass + ": element-wise, pooling, copies";
  };
  for (const auto& events : lists) {
    struct Open {
      const torch::autograd::profiler::LegacyEvent* e;
      double children_us;
      std::string scope;
    };
    std::vector<Open> stack;
    for (const auto& e : events) {
      if (e.kind() == EventKind::PushRange) {
        const std::string name = e.name();
        std::string scope = stack.empty() ? "" : stack.back().scope;
        if (name.rfind("hsure::", 0) == 0) scope = name;
        stack.push_back({&e, 0.0, scope});
      } else if (e.kind() == EventKind::PopRange && !stack.empty()) {
        const Open o = stack.back();
        stack.pop_back();
        const double total = o.e->cpuElapsedUs(e);
        if (!stack.empty()) stack.back().children_us += total;
        const std::string name = o.e->name();
        if (name.rfind("hsure::", 0) == 0) continue;
        const double own_ms = (total - o.children_us) / 1e3 / steps;
        ms[category(o.scope, name)] += own_ms;
        op_ms[(o.scope.empty() ? std::string("other") : o.scope.substr(7)) + " " + name] += own_ms;
      }
    }
  }
  // The operators themselves, the costliest first: what to compare with
  // PyTorch's profiler on the skilled path.
  std::vector<std::pair<double, std::string>> ops;
  for (const auto& [name, t] : op_ms) ops.emplace_back(t, name);
  std::sort(ops.rbegin(), ops.rend());
  nlohmann::json top = nlohmann::json::array();
  for (size_t i = 0; i < ops.size() && i < 30; ++i) top.push_back({ops[i].second, ops[i].first});
  return {{"categories", ms}, {"operators", top}};
}

}  // namespace

int main(int argc, char** argv) {
  hsure::configure_allocator();  // as the tools do (guarded_main)
  CLI::App app{"training throughput of hsure's trainer"};
  hsure::cli::add_version(app);
  int width = 64, size = 256, batch = 4, steps = 3, threads = 0;
  std::string precision = "bf16";
  bool transposed = false, no_cl = false;
  app.add_option("--width", width);
  app.add_option("--size", size);
  app.add_option("--batch", batch);
  app.add_option("--steps", steps);
  app.add_option("--threads", threads);
  app.add_option("--precision", precision);
  app.add_flag("--transposed", transposed, "use the direct ConvTranspose2d (the slow path)");
  app.add_flag("--no-channels-last", no_cl);
  bool profile = false;
  app.add_flag("--profile", profile, "also where a step's time goes (LibTorch's profiler)");
  CLI11_PARSE(app, argc, argv);
  torch::set_num_threads(threads > 0 ? threads : static_cast<int>(std::thread::hardware_concurrency()));
  hsure::train::TrainConfig c;
  c.width = width;
  c.input_size = {size, size};
  c.batch_size = batch;
  c.epochs = 2;
  c.snapshots = {};
  c.precision_cpu = precision;
  c.channels_last = !no_cl;
  c.upsample = transposed ? "transposed" : "pixel_shuffle";
  RandomData train(static_cast<int64_t>(steps) * batch, size), val(1, size);
  hsure::train::TrainOptions o;
  o.out_dir = (std::filesystem::temp_directory_path() / ("hsure_train_bench_" + std::to_string(::getpid()))).string();
  o.progress = false;
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  const long faults0 = usage.ru_minflt;
  if (profile)
    torch::autograd::profiler::enableProfilerLegacy(
        torch::profiler::impl::ProfilerConfig(torch::profiler::impl::ProfilerState::CPU));
  const auto r = hsure::train::train(c, train, val, o);
  getrusage(RUSAGE_SELF, &usage);
  const nlohmann::json prof =
      profile ? profile_categories(torch::autograd::profiler::disableProfilerLegacy(), 2 * steps) : nlohmann::json();
  std::filesystem::remove_all(o.out_dir);
  const double ms = 1000.0 * batch / r.history.back().images_per_second;
  // Minor page faults (first touches of memory) per step over both epochs.
  const double faults = static_cast<double>(usage.ru_minflt - faults0) / (2.0 * steps);
  // A step's convolution FLOPs: the forward pass's and twice them backward
  // (the gradients of the inputs and of the weights).
  const double conv_flops = 3.0 * batch * hsure::bench::unet_flops(hsure::bench::unet_layers(width, c.depth, size, 1));
  std::cout << nlohmann::json{{"ms_per_step", ms},
                              {"conv_gflop_per_step", conv_flops / 1e9},
                              {"precision", precision},
                              {"width", width},
                              {"size", size},
                              {"page_faults_per_step", faults},
                              {"allocator", hsure::allocator_description()},
                              {"profile_ms_per_step", profile ? prof["categories"] : nlohmann::json()},
                              {"profile_operators_ms_per_step", profile ? prof["operators"] : nlohmann::json()}}
                   .dump()
            << std::endl;
  return 0;
}
