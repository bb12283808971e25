#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>

#include "fpp/uncertainty.h"
#include "infer/ensemble.h"
#include "infer/measure.h"
#include "model/snapshot.h"
#include "scratch_dir.h"
#include "util/error.h"

using namespace hsure;
using namespace hsure::infer;
namespace fs = std::filesystem;

namespace {
const fs::path kScratch = hsure::test::scratch_dir("hsure_test_infer");
fs::path tmp(const std::string& name) {
  const fs::path d = kScratch / name;
  fs::remove_all(d);
  fs::create_directories(d / "snapshots");
  return d;
}

// A run directory with `copies` snapshot files of one network.
std::string fake_run(const std::string& name, const std::string& freq, int copies, const std::string& kind = "hsunet",
                     int size = 16) {
  const fs::path d = tmp(name);
  torch::manual_seed(3);
  model::UNet net = model::make_network(kind, 4, 2, 0.1);
  nlohmann::json meta = {{"kind", kind},        {"width", 4},        {"depth", 2},
                         {"dropout", 0.1},      {"frequency", freq}, {"input_size", {size, size}},
                         {"logvar_min", -16.0}, {"logvar_max", 2.0}};
  nlohmann::json run = meta;
  for (int i = 0; i < copies; ++i) {
    const std::string f = "snapshots/epoch_000" + std::to_string(i + 1) + ".pt";
    meta["epoch"] = i + 1;
    model::save_snapshot((d / f).string(), net, meta);
    run["snapshots"].push_back(f);
  }
  run["status"] = "completed";
  std::ofstream(d / "run.json") << run.dump(2);
  return d.string();
}

std::vector<cv::Mat> maps_of(const torch::Tensor& t) {  // [T, H, W]
  std::vector<cv::Mat> out;
  for (int64_t i = 0; i < t.size(0); ++i) {
    const auto c = t[i].contiguous();
    out.push_back(
        cv::Mat(static_cast<int>(c.size(0)), static_cast<int>(c.size(1)), CV_32F, c.data_ptr<float>()).clone());
  }
  return out;
}
}  // namespace

TEST(Infer, IdenticalSnapshotsHaveZeroModelVariance) {
  RunModel run = load_run(fake_run("same", "high", 2), kAllSnapshots, torch::kCPU);
  ASSERT_EQ(run.snapshots.size(), 2u);
  const auto out = run_networks(run, torch::rand({1, 1, 16, 16}), Precision::Fp32);
  ASSERT_EQ(out.mu.size(0), 2);
  EXPECT_TRUE(torch::equal(out.mu[0], out.mu[1]));
  const auto n = maps_of(out.mu.select(1, 0).select(1, 0));
  const auto ln = maps_of(out.log_s2.select(1, 0).select(1, 0));
  const fpp::EnsembleStats s = fpp::ensemble(n, ln);
  EXPECT_EQ(cv::countNonZero(s.s2_model), 0);
  EXPECT_GT(cv::countNonZero(s.s2_data), 0);
}

TEST(Infer, EnsembleOfRunsGivesEachRunItsNetworksOutputs) {
  std::vector<RunModel> runs = {load_run(fake_run("eh", "high", 2), kAllSnapshots, torch::kCPU),
                                load_run(fake_run("em", "mid", 1), kAllSnapshots, torch::kCPU)};
  torch::manual_seed(4);
  model::UNet other = model::make_network("hsunet", 4, 2, 0.1);
  runs[1].snapshots[0] = other;  // the two runs' networks differ
  const auto x = torch::rand({2, 1, 16, 16});
  for (auto precision : {Precision::Fp32, Precision::Bf16}) {
    const auto together = run_ensemble(runs, x, precision, 0, false, 2);
    ASSERT_EQ(together.size(), 2u);
    for (std::size_t r = 0; r < runs.size(); ++r) {
      const auto alone = run_networks(runs[r], x, precision);
      EXPECT_TRUE(torch::equal(together[r].mu, alone.mu)) << "run " << r;
      EXPECT_TRUE(torch::equal(together[r].log_s2, alone.log_s2)) << "run " << r;
    }
    EXPECT_FALSE(torch::allclose(together[0].mu[0], together[1].mu[0]));
  }
  EXPECT_THROW(run_ensemble(runs, x, Precision::Fp32, 0, false, -1), Error);
  EXPECT_THROW(run_ensemble(runs, torch::rand({1, 1, 32, 32}), Precision::Bf16), Error);
}

TEST(Infer, ReleasedRunsComputeWhatTheyComputedAndRefuseWhatNeedsTheTrainedNetworks) {
  std::vector<RunModel> runs = {load_run(fake_run("rh", "high", 2), kAllSnapshots, torch::kCPU),
                                load_run(fake_run("rm", "mid", 1), kAllSnapshots, torch::kCPU)};
  const auto x = torch::rand({1, 1, 16, 16});
  const auto before = run_ensemble(runs, x, Precision::Fp32, 0, false, 1);
  release_trained(runs, Precision::Fp32);
  for (const auto& r : runs) {
    EXPECT_TRUE(r.snapshots.empty());
    EXPECT_FALSE(r.folded.empty());
  }
  const auto after = run_ensemble(runs, x, Precision::Fp32, 0, false, 1);
  for (std::size_t r = 0; r < runs.size(); ++r) {
    EXPECT_TRUE(torch::equal(before[r].mu, after[r].mu)) << "run " << r;
    EXPECT_TRUE(torch::equal(before[r].log_s2, after[r].log_s2)) << "run " << r;
  }
  // MC dropout, eager passes and another precision need the trained networks.
  for (const auto& f : std::vector<std::function<void()>>{[&] { run_ensemble(runs, x, Precision::Fp32, 2); },
                                                          [&] { run_ensemble(runs, x, Precision::Fp32, 0, true); },
                                                          [&] { run_ensemble(runs, x, Precision::Bf16); }}) {
    try {
      f();
      ADD_FAILURE() << "a released run ran its trained networks";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("released"), std::string::npos) << e.what();
    }
  }
}

TEST(Infer, FrameStatisticsMatchAFloat64Reference) {
  // Two frequencies (F = 4, 1) over a 6 x 5 frame, T = 3 snapshots with random outputs.
  std::mt19937 rng(5);
  std::normal_distribution<float> g(0.0f, 1.0f);
  const int T = 3, H = 6, W = 5;
  std::vector<std::vector<cv::Mat>> mn(2), md(2), ln(2), ld(2);
  for (int i = 0; i < 2; ++i)
    for (int t = 0; t < T; ++t) {
      cv::Mat a(H, W, CV_32F), b(H, W, CV_32F), c(H, W, CV_32F), e(H, W, CV_32F);
      for (int k = 0; k < H * W; ++k) {
        a.at<float>(k) = 0.2f + 0.02f * g(rng);
        b.at<float>(k) = 0.1f + 0.02f * g(rng);
        c.at<float>(k) = -7.0f + g(rng);
        e.at<float>(k) = -7.0f + g(rng);
      }
      mn[i].push_back(a);
      md[i].push_back(b);
      ln[i].push_back(c);
      ld[i].push_back(e);
    }
  fpp::FringeSet set;
  set.projector_width = 10;
  set.projector_height = 10;
  set.fringe_counts = {4, 1};
  set.carrier_periods_px = {3, 5};
  set.psp_steps = {3, 3};
  fpp::Calibration calib;
  calib.camera.size = {W, H};
  calib.camera.K = cv::Matx33d(100, 0, 2, 0, 100, 2.5, 0, 0, 1);
  calib.camera.t = {0, 0, 100};
  calib.projector = calib.camera;
  calib.projector.size = {10, 10};
  calib.projector.t = {0, -30, 100};
  calib.fringe_count = 4;
  MeasureOptions mo;
  // High: a variance map from 1.5 at s2_phi = 0.01 to 3 at 1 (log-log linear), low: none.
  mo.recalibration = {{fpp::HeightStepModel{}, fpp::VarianceMap{{0.01, 1.0}, {1.5, 3.0}}}, fpp::PhaseRecalibration{}};
  const FrameResult r = measure_frame(mn, md, ln, ld, set, calib, mo);
  int between_knots = 0;
  for (int k = 0; k < H * W; ++k) {
    // float64 reference of docs/method.md section 9 for the high frequency.
    double mN = 0, mD = 0, dN = 0, dD = 0, vN = 0, vD = 0;
    for (int t = 0; t < T; ++t) {
      mN += mn[0][t].at<float>(k) / double(T);
      mD += md[0][t].at<float>(k) / double(T);
      dN += std::exp(double(ln[0][t].at<float>(k))) / T;
      dD += std::exp(double(ld[0][t].at<float>(k))) / T;
    }
    for (int t = 0; t < T; ++t) {
      vN += std::pow(mn[0][t].at<float>(k) - mN, 2) / T;
      vD += std::pow(md[0][t].at<float>(k) - mD, 2) / T;
    }
    const double raw = (mD * mD * (dN + vN) + mN * mN * (dD + vD)) / std::pow(mN * mN + mD * mD + 1e-12, 2);
    const double c = raw <= 0.01 ? 1.5 : raw >= 1.0 ? 3.0 : 1.5 * std::pow(2.0, std::log10(raw / 0.01) / 2);
    const double tN = c * (dN + vN), tD = c * (dD + vD);
    const double s2phi = c * raw;
    between_knots += raw > 0.01 && raw < 1.0;
    EXPECT_NEAR(r.freq[0].s2_total_n.at<float>(k) / tN, 1.0, 1e-4);
    EXPECT_NEAR(r.freq[0].s2_total_d.at<float>(k) / tD, 1.0, 1e-4);
    EXPECT_NEAR(r.freq[0].s2_phi.at<float>(k) / s2phi, 1.0, 1e-4);
    EXPECT_NEAR(r.freq[0].phase_wrapped.at<float>(k), std::atan2(mN, mD), 1e-5);
  }
  EXPECT_GT(between_knots, H * W / 2);  // the interpolation, not only the constant ends, is what is checked

  // With a height-step model before the map: s2' = model(raw, g) with g from
  // the measured height, then the map's scale at s2'; the order-error
  // probability and s_height follow the recalibrated s2_phi.
  MeasureOptions mo2 = mo;
  const fpp::HeightStepModel model{0.2, 0.9, 0.4, 0.05};
  mo2.recalibration[0].height_step = model;
  const FrameResult r2 = measure_frame(mn, md, ln, ld, set, calib, mo2);
  const cv::Mat step = fpp::height_step_mm(r2.height_mm, r2.mask_pred);
  EXPECT_GT(cv::countNonZero(step), 0);
  const FrameResult raw_frame = measure_frame(mn, md, ln, ld, set, calib, MeasureOptions{});
  for (int k = 0; k < H * W; ++k) {
    const double raw = raw_frame.freq[0].s2_phi.at<float>(k), v = model.apply(raw, step.at<float>(k));
    const double want = v * mo.recalibration[0].map.scale_at(v);
    EXPECT_NEAR(r2.freq[0].s2_phi.at<float>(k) / want, 1.0, 1e-4) << k;
    EXPECT_NEAR(r2.freq[0].s2_total_n.at<float>(k) / raw_frame.freq[0].s2_total_n.at<float>(k), want / raw,
                1e-4 * want / raw);
    EXPECT_EQ(r2.freq[1].s2_phi.at<float>(k), raw_frame.freq[1].s2_phi.at<float>(k));
    const float sh = r2.s_height_mm.at<float>(k), sh_raw = raw_frame.s_height_mm.at<float>(k);
    if (std::isfinite(sh_raw)) EXPECT_NEAR(sh / sh_raw, std::sqrt(want / raw), 1e-4 * std::sqrt(want / raw)) << k;
  }
}

TEST(Infer, MismatchedRunsAreRefused) {
  std::vector<RunModel> runs = {load_run(fake_run("h", "high", 1), kAllSnapshots, torch::kCPU),
                                load_run(fake_run("m", "mid", 1), kAllSnapshots, torch::kCPU),
                                load_run(fake_run("l", "low", 1), kAllSnapshots, torch::kCPU)};
  EXPECT_NO_THROW(check_runs(runs, {"high", "mid", "low"}));
  std::swap(runs[0], runs[1]);
  EXPECT_THROW(check_runs(runs, {"high", "mid", "low"}), Error);
  std::swap(runs[0], runs[1]);
  runs[2] = load_run(fake_run("lu", "low", 1, "unet"), kAllSnapshots, torch::kCPU);
  EXPECT_THROW(check_runs(runs, {"high", "mid", "low"}), Error);
  runs[2] = load_run(fake_run("ls", "low", 1, "hsunet", 32), kAllSnapshots, torch::kCPU);
  EXPECT_THROW(check_runs(runs, {"high", "mid", "low"}), Error);
  EXPECT_THROW(run_networks(runs[0], torch::rand({1, 1, 32, 32}), Precision::Fp32), Error);
  EXPECT_THROW(load_run(tmp("empty").string(), kAllSnapshots, torch::kCPU), Error);
  EXPECT_EQ(load_run(fake_run("three", "high", 3), 2, torch::kCPU).snapshot_files,
            (std::vector<std::string>{"snapshots/epoch_0002.pt", "snapshots/epoch_0003.pt"}));
  EXPECT_THROW(load_run(fake_run("one", "high", 1), 2, torch::kCPU), Error);
}
