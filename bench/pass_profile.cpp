// Where the time of one bf16 network pass goes: each step of model::DnnlUNet's
// plan, waited for and timed inside passes of twelve networks one after
// another (so each pass reads its own weights, as in hsure-infer), against
// the same convolution alone as a bare oneDNN primitive, with its weights
// and activations hot in the cache and with its weights cold, and against
// the bf16 roofline (one large convolution) on as many threads:
//   pass_profile --width W --size S [--frames F] [--threads T] [--passes P]
// prints JSON: the pass time without waiting between the steps, the sum of
// the profiled steps, and per step (name, level as model::PassStep) the
// mean time inside the passes and the medians alone.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <chrono>
#include <iostream>
#include <map>
#include <stdexcept>
#include <utility>

#include "conv_probe.h"
#include "model/inference_unet.h"
#include "model/unet.h"
#include "util/cli_options.h"
#include "util/malloc_tuning.h"
#include "util/version.h"

int main(int argc, char** argv) {
  hsure::configure_allocator();  // as the tools do (guarded_main)
  CLI::App app{"per-step profile of the bf16 oneDNN plan of a UNet pass"};
  hsure::cli::add_version(app);
  int width = 64, size = 256, frames = 1, threads = 1, passes = 48;
  app.add_option("--width", width);
  app.add_option("--size", size);
  app.add_option("--frames", frames, "frames per network pass");
  app.add_option("--threads", threads, "threads of each pass (hsure-infer runs one network per core)");
  app.add_option("--passes", passes, "profiled passes, over the twelve networks in turn");
  CLI11_PARSE(app, argc, argv);
#ifndef HSURE_HAVE_DNNL
  std::cerr << "pass_profile needs the build with the shared oneDNN (HSURE_HAVE_DNNL)\n";
  return 1;
#else
  using Clock = std::chrono::steady_clock;
  using hsure::bench::Layer;
  torch::set_num_threads(threads);
  torch::NoGradGuard ng;
  torch::manual_seed(0);
  std::vector<hsure::model::InferenceUNet> nets;
  for (int i = 0; i < 12; ++i) {
    hsure::model::UNet trained(hsure::model::UNetOptions().width(width).depth(4));
    trained->eval();
    nets.emplace_back(trained, torch::kBFloat16);
    if (!nets.back()->dnnl()) {
      std::cerr << "pass_profile: the bf16 networks do not run as oneDNN plans in this build\n";
      return 1;
    }
  }
  const auto x = torch::rand({frames, 1, size, size});
  for (auto& n : nets) n->dnnl()->forward(x);  // the plans of this input size
  // The passes as hsure-infer runs them (no wait between the steps), then profiled.
  const auto t0 = Clock::now();
  for (int p = 0; p < passes; ++p) nets[p % 12]->dnnl()->forward(x);
  const double pass = std::chrono::duration<double>(Clock::now() - t0).count() / passes;
  std::map<std::pair<std::string, int64_t>, double> in_pass;
  std::vector<std::pair<std::string, int64_t> > order;
  double profiled = 0;
  for (int p = 0; p < passes; ++p) {
    std::vector<hsure::model::PassStep> steps;
    nets[p % 12]->dnnl()->forward(x, &steps);
    for (const auto& s : steps) {
      const auto key = std::make_pair(std::string(s.name), s.level);
      if (!in_pass.count(key)) order.push_back(key);
      in_pass[key] += s.seconds / passes;
      profiled += s.seconds / passes;
    }
  }
  // Each of the plan's convolutions alone (the first reads 2 channels, as the plan's).
  const int repeats = 15;
  std::map<std::pair<std::string, int64_t>, std::pair<double, double> > alone;
  std::map<std::pair<std::string, int64_t>, double> gflop;
  auto median = [](const std::vector<double>& t) { return t[t.size() / 2]; };
  for (const Layer& l : hsure::bench::unet_layers(width, 4, size, 2, true)) {
    const auto key = std::make_pair(std::string(l.name), l.level);
    if (!in_pass.count(key)) throw std::logic_error("pass_profile: no step " + key.first + " in the plan's passes");
    alone[key].first += median(hsure::bench::dnnl_conv_times(frames, l, repeats));
    alone[key].second += median(hsure::bench::dnnl_conv_times(frames, l, repeats, true));
  }
  for (const Layer& l : hsure::bench::unet_layers(width, 4, size, 1, true))
    gflop[{l.name, l.level}] += frames * hsure::bench::layer_flops(l) / 1e9;
  const Layer big{256, 256, 3, 128};
  const double roofline = 4 * hsure::bench::layer_flops(big) / median(hsure::bench::dnnl_conv_times(4, big, repeats));
  nlohmann::json steps = nlohmann::json::array();
  for (const auto& key : order) {
    nlohmann::json s{{"name", key.first}, {"level", key.second}, {"in_pass_ms", 1e3 * in_pass[key]}};
    if (alone.count(key)) {
      s["gflop"] = gflop[key];
      s["alone_ms"] = 1e3 * alone[key].first;
      s["alone_cold_weights_ms"] = 1e3 * alone[key].second;
    }
    steps.push_back(s);
  }
  std::cout << nlohmann::json{{"width", width},
                              {"size", size},
                              {"frames", frames},
                              {"threads", threads},
                              {"passes", passes},
                              {"pass_ms", 1e3 * pass},
                              {"profiled_pass_ms", 1e3 * profiled},
                              {"roofline_bf16_tflops", roofline / 1e12},
                              {"steps", steps}}
                   .dump()
            << std::endl;
  return 0;
#endif
}
