// Training throughput of our trainer (the real train() loop) on random data:
//   train_bench --width W --size S --batch B --steps N --precision fp32|bf16
//               [--transposed] [--no-channels-last] [--threads T]
// prints {"ms_per_step": ...}, measured over the second of two epochs of N
// steps (the first warms up oneDNN's kernels).
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <sys/resource.h>
#include <unistd.h>

#include <filesystem>
#include <iostream>
#include <thread>

#include "train/trainer.h"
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
}  // namespace

int main(int argc, char** argv) {
  hsure::configure_allocator();  // as the tools do (guarded_main)
  CLI::App app{"training throughput of hsure's trainer"};
  app.set_version_flag("--version", hsure::version_line());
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
  const auto r = hsure::train::train(c, train, val, o);
  getrusage(RUSAGE_SELF, &usage);
  std::filesystem::remove_all(o.out_dir);
  const double ms = 1000.0 * batch / r.history.back().images_per_second;
  // Minor page faults (first touches of memory) per step over both epochs.
  const double faults = static_cast<double>(usage.ru_minflt - faults0) / (2.0 * steps);
  std::cout << nlohmann::json{{"ms_per_step", ms},
                              {"precision", precision},
                              {"width", width},
                              {"size", size},
                              {"page_faults_per_step", faults},
                              {"allocator", hsure::allocator_description()}}
                   .dump()
            << std::endl;
  return 0;
}
