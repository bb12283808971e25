// The GPU check (scripts/gpu_check.sh): on --device cuda, a few training
// steps with fp16 autocast and the GradScaler, then the folded inference
// network in fp16 against the eval-mode fp32 network, and the time per
// frame of the article's 12 passes at --size. Prints one JSON object and
// exits non-zero when a check fails. Runs on a CPU too (bf16, no scaler).
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <filesystem>
#include <functional>
#include <iostream>

#include "model/inference_unet.h"
#include "train/trainer.h"
#include "util/cli_options.h"
#include "util/malloc_tuning.h"
#include "util/version.h"

namespace {
class RandomData : public hsure::train::TrainData {
 public:
  RandomData(int64_t n, int64_t size) : n_(n), size_(size) {}
  int64_t size() const override { return n_; }
  std::vector<int64_t> image_size() const override { return {size_, size_}; }
  hsure::train::Batch get(const std::vector<int64_t>& idx) override {
    const int64_t b = static_cast<int64_t>(idx.size());
    torch::manual_seed(idx.front());
    const auto x = torch::rand({b, 1, size_, size_});
    return {x, torch::cat({torch::sin(6 * x), torch::cos(6 * x)}, 1) * 0.3, torch::ones({b, 1, size_, size_})};
  }

 private:
  int64_t n_, size_;
};
}  // namespace

int main(int argc, char** argv) {
  hsure::configure_allocator();  // as the tools do (guarded_main)
  CLI::App app{"HSURE GPU check"};
  hsure::cli::add_version(app);
  std::string device = "cuda";
  int width = 64, size = 256, train_size = 128;
  app.add_option("--device", device)->check(CLI::IsMember({"cpu", "cuda"}));
  app.add_option("--width", width);
  app.add_option("--size", size);
  app.add_option("--train-size", train_size);
  CLI11_PARSE(app, argc, argv);
  nlohmann::json out = {{"device", device}, {"cuda_available", torch::cuda::is_available()}};
  bool ok = true;
  try {
    const torch::Device dev = device == "cuda" ? torch::Device(torch::kCUDA) : torch::Device(torch::kCPU);
    hsure::train::TrainConfig c;
    c.width = 8;
    c.depth = 4;
    c.epochs = 2;
    c.snapshots = {1, 2};
    c.T_0 = 1;
    c.input_size = {train_size, train_size};
    c.precision_cpu = "bf16";
    c.precision_cuda = "fp16";
    RandomData train(8, train_size), val(4, train_size);
    hsure::train::TrainOptions o;
    o.out_dir = (std::filesystem::temp_directory_path() / "hsure_gpu_check").string();
    o.device = dev;
    o.progress = false;
    const auto r = hsure::train::train(c, train, val, o);
    out["train"] = {{"status", r.status}, {"val_loss", r.best_val}, {"skipped_steps", r.history.back().skipped_steps}};
    ok &= std::isfinite(r.best_val) && r.snapshots.size() == 2;

    torch::NoGradGuard ng;
    torch::manual_seed(0);
    hsure::model::UNet net(hsure::model::UNetOptions().width(width).depth(4));
    net->to(dev);
    net->eval();
    const auto x = torch::rand({1, 1, size, size}, torch::TensorOptions().device(dev));
    const auto ref = net->forward(x);
    const auto dtype = dev.is_cuda() ? torch::kHalf : torch::kBFloat16;
    hsure::model::InferenceUNet fast(net, dtype);
    fast->to(dev);
    const auto y = fast->forward(x);
    const double rel = ((y - ref).abs().max() / ref.abs().max()).item<double>();
    out["inference"] = {{"dtype", dev.is_cuda() ? "fp16" : "bf16"}, {"max_relative_difference", rel}};
    ok &= rel < 0.05;
    // The article's 12 passes per frame (one network 12 times: the same
    // work as 12 snapshots of one shape), after a warm-up pass. Reading a
    // result back to the host waits for the device (LibTorch 1.13 has no
    // torch::cuda::synchronize).
    auto twelve_passes_ms = [&](const std::function<torch::Tensor()>& pass) {
      pass().sum().item<float>();
      const auto t0 = std::chrono::steady_clock::now();
      torch::Tensor last;
      for (int i = 0; i < 12; ++i) last = pass();
      last.sum().item<float>();
      return 1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    };
    out["inference"]["ms_per_frame_12_passes"] = twelve_passes_ms([&] { return fast->forward(x); });
    out["inference"]["eager_fp32_ms_per_frame_12_passes"] = twelve_passes_ms([&] { return net->forward(x); });
  } catch (const std::exception& e) {
    out["error"] = e.what();
    ok = false;
  }
  out["ok"] = ok;
  std::cout << out.dump(2) << std::endl;
  return ok ? 0 : 1;
}
