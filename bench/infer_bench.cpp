// Inference cost of the 12-network ensemble (3 frequencies x 4 snapshots) on
// one frame, our paths against each other, and the bf16 convolution roofline
// of this machine measured in the same run:
//   infer_bench --width W --size S [--frames F] [--threads T] [--plans-only]
//   infer_bench --startup new|old --width W --size S --frames F [--threads T] [--precision P]
//   infer_bench --precision fp32 --width W --size S [--frames F] [--threads T]
// prints JSON: ms per frame for eager fp32, folded fp32 (the float32 plans
// where oneDNN has float32 kernels, as hsure-infer runs fp32), folded bf16 on
// ATen's convolutions, folded bf16 (the oneDNN plans where the build has
// them) one network after another and side by side, and the faster of the
// two, which hsure-infer picks; the network's FLOPs and those the plan
// executes (fewer: it merges the upsampling into the decoder convolution),
// the achieved bf16 FLOP/s (the network's FLOPs over the time) and the
// roofline: one large bf16 convolution through ATen and through a bare
// oneDNN primitive.
// --startup measures only the one-time work of the bf16 ensemble in a fresh
// process, as hsure-infer measure does it: loading the 12 snapshots (saved
// to a temporary folder first), folding, preparing the input size, and the
// first pass (the first result's latency), then the per-frame time, and for
// "new" the setup once more in the same process (warm memory). "new"
// is today's setup (model::fold_concurrently, model::prepare_concurrently,
// no pass); "old" the setup before it (folding one network after another,
// then two passes each way to choose the lanes, infer::tune_lanes).
// --precision fp32 is the path of CPUs without native bf16 (hsure-infer's
// auto there): eager fp32 against the folded fp32 networks on ATen in both
// memory formats and as float32 oneDNN plans (one network after another and
// side by side), and the fp32 roofline (the fastest of large fp32
// convolutions through ATen in either format and as a bare oneDNN primitive
// in its channel blocks and on NHWC); with --startup, the fp32 ensemble's
// one-time work.
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <limits>
#include <thread>

#include <unistd.h>

#include "conv_probe.h"
#include "model/inference_unet.h"
#include "model/precision.h"
#include "model/snapshot.h"
#include "model/unet.h"
#include "util/cli_options.h"
#include "util/malloc_tuning.h"
#include "util/version.h"

namespace {
using Clock = std::chrono::steady_clock;
using hsure::bench::unet_flops;
using hsure::bench::unet_layers;

// The fastest of `repeats` runs after a warm-up (oneDNN builds its kernels on first use).
double seconds(const std::function<void()>& f, int repeats) {
  f();
  double best = 1e30;
  for (int i = 0; i < repeats; ++i) {
    const auto t0 = Clock::now();
    f();
    best = std::min(best, std::chrono::duration<double>(Clock::now() - t0).count());
  }
  return best;
}

// The 12 networks of the ensemble (3 frequencies x 4 snapshots), random
// weights from seed 0, in eval mode.
std::vector<hsure::model::UNet> random_ensemble(int width) {
  torch::manual_seed(0);
  std::vector<hsure::model::UNet> nets;
  for (int i = 0; i < 12; ++i) {
    nets.emplace_back(hsure::model::UNetOptions().width(width).depth(4));
    nets.back()->eval();
  }
  return nets;
}

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

int startup_figures(bool today, int width, int size, int frames, torch::ScalarType dtype) {
  namespace model = hsure::model;
  torch::NoGradGuard ng;
  const auto dir = std::filesystem::temp_directory_path() / ("hsure-startup-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  torch::manual_seed(0);
  for (int i = 0; i < 12; ++i) {
    model::UNet net(model::UNetOptions().width(width).depth(4));
    model::save_snapshot((dir / (std::to_string(i) + ".pt")).string(), net,
                         {{"kind", "hsunet"}, {"width", width}, {"depth", 4}, {"dropout", 0.1}});
  }
  auto load_all = [&] {
    std::vector<model::UNet> nets;
    for (int i = 0; i < 12; ++i) nets.push_back(model::load_snapshot((dir / (std::to_string(i) + ".pt")).string()).net);
    return nets;
  };
  auto t0 = Clock::now();
  std::vector<model::UNet> trained = load_all();
  const double load = since(t0);
  const auto x = torch::rand({frames, 1, size, size});
  t0 = Clock::now();
  std::vector<model::InferenceUNet> nets;
  int lanes = 1;
  double fold = 0, prepare = 0;
  if (today) {
    nets = model::fold_concurrently(trained, dtype);
    fold = since(t0);
    // As hsure-infer (infer::release_trained): the trained networks go
    // before the plans are prepared.
    trained.clear();
    lanes = model::auto_lanes(nets);
    const auto t1 = Clock::now();
    model::prepare_concurrently(nets, {frames, 1, size, size}, lanes);
    prepare = since(t1);
  } else {
    for (auto& n : trained) {
      n->eval();
      nets.emplace_back(n, dtype);
    }
    fold = since(t0);
    const auto t1 = Clock::now();
    // infer::tune_lanes: a pass side by side, one after another, then one
    // timed pass each way.
    const int side = model::auto_lanes(nets);
    model::forward_concurrently(nets, x, side);
    model::forward_concurrently(nets, x, 1);
    const auto t2 = Clock::now();
    model::forward_concurrently(nets, x, side);
    const double side_s = since(t2);
    const auto t3 = Clock::now();
    model::forward_concurrently(nets, x, 1);
    lanes = side_s < since(t3) ? side : 1;
    prepare = since(t1);
  }
  const double setup = since(t0);
  const auto t4 = Clock::now();
  model::forward_concurrently(nets, x, lanes);
  const double first = since(t4);
  const double steady = seconds([&] { model::forward_concurrently(nets, x, lanes); }, 2);
  // Today's setup once more in this process, the first networks released,
  // into memory the allocator already holds: what the first setup spent on
  // first touches of fresh memory (page faults, on a VM also the host's) is
  // the difference.
  double setup_again = 0;
  if (today) {
    nets.clear();
    trained = load_all();
    const auto t5 = Clock::now();
    auto again = model::fold_concurrently(trained, dtype);
    trained.clear();
    model::prepare_concurrently(again, {frames, 1, size, size}, lanes);
    setup_again = since(t5);
  }
  std::filesystem::remove_all(dir);
  std::cout << nlohmann::json{{"setup", today ? "new" : "old"},
                              {"precision", dtype == torch::kFloat32 ? "fp32" : "bf16"},
                              {"width", width},
                              {"size", size},
                              {"frames", frames},
                              {"lanes", lanes},
                              {"load_s", load},
                              {"fold_s", fold},
                              {"prepare_s", prepare},
                              {"setup_s", setup},
                              {"setup_again_s", setup_again},
                              {"first_pass_s", first},
                              {"first_result_after_s", load + setup + first},
                              {"steady_ms_per_frame", 1e3 * steady / frames},
                              {"allocator", hsure::allocator_description()}}
                   .dump()
            << std::endl;
  return 0;
}

// The fp32 paths and the fp32 roofline, the best of `repeats` runs each
// after a warm-up, measured `rounds` times interleaved (this shared machine
// has slow phases): eager; the folded networks on ATen in both memory
// formats; the float32 oneDNN plans one network after another (all threads
// each) and side by side (one lane per thread), hsure-infer's default.
int fp32_figures(int width, int size, int frames, int repeats, int rounds) {
  namespace model = hsure::model;
  torch::NoGradGuard ng;
  const int64_t c = 256, hw = 128, b = 4;
  const double big_flops = 2.0 * c * c * 9 * hw * hw * b;
  const auto big_x = torch::rand({b, c, hw, hw}).contiguous(at::MemoryFormat::ChannelsLast);
  const auto big_w = torch::rand({c, c, 3, 3}).contiguous(at::MemoryFormat::ChannelsLast);
  double roof_aten = 0, roof_dnnl = 0, roof_dnnl_nhwc = 0;
  std::vector<model::UNet> nets = random_ensemble(width);
  // ATen in the memory format it is fastest in on this CPU (hsure-infer's
  // where there is no plan) and in the other one; the plans.
  std::vector<model::InferenceUNet> aten, other, plans;
  const bool channels_last = model::cpu_has_avx512();
  for (auto& n : nets) {
    aten.emplace_back(n, torch::kFloat32, false);
    other.emplace_back(n, torch::kFloat32, false, !channels_last);
    plans.emplace_back(n, torch::kFloat32);
  }
  const bool have_plans = plans.front()->uses_dnnl();  // false also for widths that are not whole blocks
  const int side_lanes = model::auto_lanes(plans);
  const auto x = torch::rand({frames, 1, size, size});
  double eager = 1e30, fast = 1e30, slow = 1e30, plan_one = 1e30, plan_side = 1e30;
  // The bar: the fastest of large fp32 convolutions in either format (on
  // AVX2 NCHW is faster, and deep 512-channel layers faster than 256), and
  // as a bare oneDNN primitive in its channel blocks (the plans' layout) and
  // on NHWC.
  const auto deep_x = torch::rand({b, 2 * c, hw / 4, hw / 4}), deep_w = torch::rand({2 * c, 2 * c, 3, 3});
  const double deep_flops = 2.0 * 4 * c * c * 9 * (hw / 4) * (hw / 4) * b;
  const auto big_nchw = big_x.contiguous(), big_w_nchw = big_w.contiguous();
  auto each = [](std::vector<model::InferenceUNet>& group, const torch::Tensor& in) {
    for (auto& n : group) n->forward(in);
  };
  for (int r = 0; r < rounds; ++r) {
    roof_aten = std::max(roof_aten, big_flops / seconds([&] { torch::conv2d(big_x, big_w, {}, 1, 1); }, 5));
    roof_aten = std::max(roof_aten, big_flops / seconds([&] { torch::conv2d(big_nchw, big_w_nchw, {}, 1, 1); }, 5));
    roof_aten = std::max(roof_aten, deep_flops / seconds([&] { torch::conv2d(deep_x, deep_w, {}, 1, 1); }, 5));
#ifdef HSURE_HAVE_DNNL
    using dt = dnnl::memory::data_type;
    using tag = dnnl::memory::format_tag;
    const tag blocked = channels_last ? tag::nChw16c : tag::nChw8c;
    for (const auto& [l, f] : {std::pair{hsure::bench::Layer{c, c, 3, hw}, big_flops},
                               std::pair{hsure::bench::Layer{2 * c, 2 * c, 3, hw / 4}, deep_flops}}) {
      roof_dnnl = std::max(roof_dnnl, f / hsure::bench::dnnl_conv_times(b, l, 5, false, dt::f32, blocked).front());
      roof_dnnl_nhwc =
          std::max(roof_dnnl_nhwc, f / hsure::bench::dnnl_conv_times(b, l, 5, false, dt::f32, tag::nhwc).front());
    }
#endif
    eager = std::min(eager, seconds(
                                [&] {
                                  for (auto& n : nets) n->forward(x);
                                },
                                repeats));
    fast = std::min(fast, seconds([&] { each(aten, x); }, repeats));
    slow = std::min(slow, seconds([&] { each(other, x); }, repeats));
    if (have_plans) {
      plan_one = std::min(plan_one, seconds([&] { model::forward_concurrently(plans, x, 1); }, repeats));
      plan_side = std::min(plan_side, seconds([&] { model::forward_concurrently(plans, x, side_lanes); }, repeats));
    }
  }
  const double roof = std::max({roof_aten, roof_dnnl, roof_dnnl_nhwc});
  const double peak = hsure::bench::fma_peak_flops(at::get_num_threads(), channels_last);
  const double flops = 12 * unet_flops(unet_layers(width, 4, size, 1)) * frames;
  const std::vector<bool> merged =
      have_plans ? plans.front()->dnnl()->merged_stages(frames, size, size) : std::vector<bool>{};
  const double plan_flops = 12 * unet_flops(unet_layers(width, 4, size, 1, true, merged)) * frames;
  const double ours = have_plans ? std::min(plan_one, plan_side) : fast;
  auto ms = [&](double s) { return s < 1e29 ? nlohmann::json(1e3 * s / frames) : nlohmann::json(nullptr); };
  std::cout << nlohmann::json{{"precision", "fp32"},
                              {"width", width},
                              {"size", size},
                              {"frames", frames},
                              {"eager_fp32_ms_per_frame", ms(eager)},
                              {"aten_fp32_ms_per_frame", ms(fast)},
                              {"aten_fp32_format", channels_last ? "channels_last" : "nchw"},
                              {"aten_fp32_other_format_ms_per_frame", ms(slow)},
                              {"plan_fp32_ms_per_frame", ms(plan_one)},
                              {"plan_fp32_side_by_side_ms_per_frame", ms(plan_side)},
                              {"side_by_side_lanes", side_lanes},
                              {"hsure_path",
                               have_plans ? (plan_side <= plan_one ? "plan, side by side" : "plan, one after another")
                                          : "aten"},
                              {"hsure_fp32_ms_per_frame", ms(ours)},
                              {"gflop_per_frame", flops / frames / 1e9},
                              {"plan_gflop_per_frame", plan_flops / frames / 1e9},
                              {"plan_merged_stages", merged},
                              {"achieved_fp32_tflops", flops / ours / 1e12},
                              {"achieved_executed_fp32_tflops", (have_plans ? plan_flops : flops) / ours / 1e12},
                              {"achieved_aten_fp32_tflops", flops / fast / 1e12},
                              {"fma_peak_fp32_tflops", peak / 1e12},
                              {"roofline_fp32_tflops", roof / 1e12},
                              {"roofline_aten_fp32_tflops", roof_aten / 1e12},
                              {"roofline_dnnl_blocked_fp32_tflops", roof_dnnl / 1e12},
                              {"roofline_dnnl_nhwc_fp32_tflops", roof_dnnl_nhwc / 1e12}}
                   .dump()
            << std::endl;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  hsure::configure_allocator();  // as the tools do (guarded_main)
  CLI::App app{"inference cost of the 12-network ensemble"};
  hsure::cli::add_version(app);
  int width = 64, size = 256, frames = 1, threads = 0, repeats = 2;
  app.add_option("--width", width);
  app.add_option("--size", size);
  app.add_option("--frames", frames, "frames per network pass");
  app.add_option("--threads", threads);
  app.add_option("--repeats", repeats);
  bool plans_only = false;
  app.add_flag("--plans-only", plans_only, "only the bf16 plans and the roofline (no eager, folded fp32 or ATen bf16)");
  bool with_aten = false;
  app.add_flag("--with-aten", with_aten, "with --plans-only: also the folded bf16 networks on ATen");
  std::string startup;
  app.add_option("--startup", startup, "only the one-time work, today's (new) or the previous (old) setup")
      ->check(CLI::IsMember({"new", "old"}));
  int rounds = 4;
  app.add_option("--rounds", rounds, "fp32: interleaved rounds of measurements (the best kept)");
  std::string precision = "bf16";
  app.add_option("--precision", precision, "bf16 (the oneDNN plans) or fp32 (CPUs without native bf16)")
      ->check(CLI::IsMember({"bf16", "fp32"}));
  CLI11_PARSE(app, argc, argv);
  torch::set_num_threads(threads > 0 ? threads : static_cast<int>(std::thread::hardware_concurrency()));
  const auto dtype = precision == "fp32" ? torch::kFloat32 : torch::kBFloat16;
  if (!startup.empty()) return startup_figures(startup == "new", width, size, frames, dtype);
  if (precision == "fp32") return fp32_figures(width, size, frames, repeats, rounds);
  torch::NoGradGuard ng;
  // The roofline: one large bf16 channels-last 3x3 convolution, through
  // ATen and as a bare oneDNN primitive; the faster is the bar. Measured
  // again between the network measurements below and the best kept: this
  // shared machine has slow phases, which must not lower the bar.
  const int64_t c = 256, hw = 128, b = 4;
  const double big_flops = 2.0 * c * c * 9 * hw * hw * b;
  const auto big_x = torch::rand({b, c, hw, hw}).to(torch::kBFloat16).contiguous(at::MemoryFormat::ChannelsLast);
  const auto big_w = torch::rand({c, c, 3, 3}).to(torch::kBFloat16).contiguous(at::MemoryFormat::ChannelsLast);
  double roof_aten = 0, roof_dnnl = 0;
  auto measure_roofline = [&] {
    roof_aten = std::max(roof_aten, big_flops / seconds([&] { torch::conv2d(big_x, big_w, {}, 1, 1); }, 5));
#ifdef HSURE_HAVE_DNNL
    roof_dnnl = std::max(roof_dnnl, big_flops / hsure::bench::dnnl_conv_times(b, {c, c, 3, hw}, 5).front());
#endif
  };
  measure_roofline();
  // The plan's convolutions, each alone as a bare primitive (its first layer
  // reading 2 channels, one of them zero padding; its sub-pixel
  // convolutions), summed over one pass: what the plan
  // would take with no cost between its convolutions and its weights in
  // cache. Also re-measured between the network measurements, the best kept.
  // And the same with cold weights.
  double bare_layers = 1e30, bare_layers_cold = 1e30;
  auto measure_bare_layers = [&] {
#ifdef HSURE_HAVE_DNNL
    double sum = 0, sum_cold = 0;
    for (const auto& l : unet_layers(width, 4, size, 2, true)) {
      sum += hsure::bench::dnnl_conv_times(frames, l, 3).front();
      sum_cold += hsure::bench::dnnl_conv_times(frames, l, 3, true).front();
    }
    bare_layers = std::min(bare_layers, sum);
    bare_layers_cold = std::min(bare_layers_cold, sum_cold);
#else
    bare_layers = bare_layers_cold = 0;
#endif
  };
  std::vector<hsure::model::UNet> nets = random_ensemble(width);
  const auto x = torch::rand({frames, 1, size, size});
  // The skipped paths are reported as null.
  const double skipped = std::numeric_limits<double>::quiet_NaN();
  const double eager = plans_only ? skipped
                                  : seconds(
                                        [&] {
                                          for (auto& n : nets) n->forward(x);
                                        },
                                        repeats);
  std::vector<hsure::model::InferenceUNet> fp32, bf16, bf16_aten;
  // One-time cost of the bf16 path: folding, and on the first pass of an
  // input size the oneDNN primitives and their reordered weights, for both
  // ways of running the networks (hsure-infer's setup builds both).
  const auto setup0 = Clock::now();
  for (auto& n : nets) bf16.emplace_back(n, torch::kBFloat16);
  hsure::model::forward_concurrently(bf16, x, hsure::model::auto_lanes(bf16));
  for (auto& n : bf16) n->forward(x);
  const double setup = std::chrono::duration<double>(Clock::now() - setup0).count();
  const bool aten_too = !plans_only || with_aten;
  for (auto& n : nets) {
    if (!plans_only) fp32.emplace_back(n, torch::kFloat32);
    if (aten_too) bf16_aten.emplace_back(n, torch::kBFloat16, false);
  }
  const double folded = plans_only ? skipped
                                   : seconds(
                                         [&] {
                                           for (auto& n : fp32) n->forward(x);
                                         },
                                         repeats);
  // Interleaved, so that a slower phase of this shared machine hits both.
  // "One network": the first network 12 times, its weights then warm in
  // the cache, against 12 networks each streaming its own.
  // The networks side by side (model::forward_concurrently, one per
  // thread) and one after another on all threads; hsure-infer's setup times
  // one pass each way and keeps the faster (infer::tune_lanes).
  double side = 1e30, sequential = 1e30, aten = aten_too ? 1e30 : skipped, one = 1e30;
  const int lanes = hsure::model::auto_lanes(bf16);
  double side_by_side_difference = 0;
  {
    const auto together = hsure::model::forward_concurrently(bf16, x, lanes);
    for (std::size_t i = 0; i < bf16.size(); ++i)
      side_by_side_difference =
          std::max(side_by_side_difference, (together[i] - bf16[i]->forward(x)).abs().max().item<double>());
  }
  for (int r = 0; r < 4; ++r) {
    side = std::min(side, seconds([&] { hsure::model::forward_concurrently(bf16, x, lanes); }, repeats));
    if (aten_too)
      aten = std::min(aten, seconds(
                                [&] {
                                  for (auto& n : bf16_aten) n->forward(x);
                                },
                                repeats));
    sequential = std::min(sequential, seconds(
                                          [&] {
                                            for (auto& n : bf16) n->forward(x);
                                          },
                                          repeats));
    one = std::min(one, seconds(
                            [&] {
                              for (int i = 0; i < 12; ++i) bf16.front()->forward(x);
                            },
                            repeats));
    measure_roofline();
    measure_bare_layers();
  }
  const double fast = std::min(side, sequential);
  const double roof = std::max(roof_aten, roof_dnnl);
  const double flops = 12 * unet_flops(unet_layers(width, 4, size, 1)) * frames;
  const double plan_flops = 12 * unet_flops(unet_layers(width, 4, size, 1, true)) * frames;
  std::cout << nlohmann::json{{"width", width},
                              {"size", size},
                              {"frames", frames},
                              {"eager_fp32_ms_per_frame", 1e3 * eager / frames},
                              {"folded_fp32_ms_per_frame", 1e3 * folded / frames},
                              {"folded_bf16_aten_ms_per_frame", 1e3 * aten / frames},
                              {"folded_bf16_ms_per_frame", 1e3 * fast / frames},
                              {"folded_bf16_side_by_side_ms_per_frame", 1e3 * side / frames},
                              {"folded_bf16_sequential_ms_per_frame", 1e3 * sequential / frames},
                              {"lanes", lanes},
                              {"side_by_side_max_abs_difference", side_by_side_difference},
                              {"dnnl_plan", bf16.front()->uses_dnnl()},
                              {"bf16_setup_and_first_passes_ms", 1e3 * setup},
                              {"gflop_per_frame", flops / frames / 1e9},
                              {"plan_gflop_per_frame", plan_flops / frames / 1e9},
                              {"achieved_bf16_tflops", flops / fast / 1e12},
                              {"plan_executed_bf16_tflops", plan_flops / fast / 1e12},
                              {"roofline_bf16_tflops", roof / 1e12},
                              {"dot_peak_bf16_tflops", hsure::bench::bf16_dot_peak_flops(at::get_num_threads()) / 1e12},
                              {"roofline_aten_bf16_tflops", roof_aten / 1e12},
                              {"roofline_dnnl_bf16_tflops", roof_dnnl / 1e12},
                              {"bare_layers_ms_per_pass", 1e3 * bare_layers},
                              {"bare_layers_cold_weights_ms_per_pass", 1e3 * bare_layers_cold},
                              {"bf16_ms_per_pass", 1e3 * fast / 12},
                              {"bf16_side_by_side_ms_per_pass", 1e3 * side / 12},
                              {"bf16_sequential_ms_per_pass", 1e3 * sequential / 12},
                              {"bf16_one_network_ms_per_pass", 1e3 * one / 12}}
                   .dump()
            << std::endl;
  return 0;
}
