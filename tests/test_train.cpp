#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <numeric>
#include <regex>
#include <set>
#include <sstream>

#include <opencv2/core.hpp>

#include "doc_keys.h"
#include "fpp/uncertainty.h"
#include "model/unet.h"
#include "scratch_dir.h"
#include "train/adamw.h"
#include "train/amp.h"
#include "train/loss.h"
#include "train/scheduler.h"
#include "train/train_config.h"
#include "train/trainer.h"
#include "util/error.h"

using namespace hsure;
using namespace hsure::train;
namespace fs = std::filesystem;

namespace {

const fs::path kScratch = hsure::test::scratch_dir("hsure_test_train");
fs::path tmp(const std::string& name) {
  const fs::path d = kScratch / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

double softplus(double x) { return x > 30 ? x : std::log1p(std::exp(x)); }
double bound(double r, double lo, double hi) { return lo + softplus((hi - softplus(hi - r)) - lo); }

// Synthetic fringe images held in memory: input cos(kx y + ...), targets B sin, B cos.
class MemoryData : public TrainData {
 public:
  MemoryData(int n, int size, std::uint64_t seed) : size_(size) {
    torch::manual_seed(seed);
    const auto y = torch::arange(size, torch::kFloat32).view({1, 1, size, 1}).expand({n, 1, size, size});
    const auto x = torch::arange(size, torch::kFloat32).view({1, 1, 1, size}).expand({n, 1, size, size});
    const auto k = torch::rand({n, 1, 1, 1}) * 0.3 + 0.3, c = torch::rand({n, 1, 1, 1}) * 0.6 + 0.6;
    const auto phi = k * y + 0.05 * x;
    const auto B = 0.3 + 0.1 * torch::rand({n, 1, 1, 1});
    input_ = 0.5 + 0.4 * torch::cos(phi) * torch::cos(c * x);
    target_ = torch::cat({B * torch::sin(phi), B * torch::cos(phi)}, 1);
    mask_ = torch::ones({n, 1, size, size});
  }
  int64_t size() const override { return input_.size(0); }
  std::vector<int64_t> image_size() const override { return {size_, size_}; }
  Batch get(const std::vector<int64_t>& idx) override {
    ++calls;
    const auto i = torch::tensor(idx, torch::kLong);
    Batch b{input_.index_select(0, i), target_.index_select(0, i), mask_.index_select(0, i)};
    if (poison_after >= 0 && calls > poison_after) b.input = b.input * std::nan("");
    if (drift) b.target = b.target + 10.0 * calls;
    return b;
  }
  torch::Tensor input_, target_, mask_;
  int64_t size_;
  int calls = 0, poison_after = -1;
  bool drift = false;
};

TrainConfig tiny_config() {
  TrainConfig c;
  c.width = 4;
  c.depth = 2;
  c.epochs = 4;
  c.T_0 = 2;
  c.snapshots = {2, 4};
  c.loss.beta_warmup_epochs = 2;
  c.input_size = {16, 16};
  c.batch_size = 4;
  c.seed = 5;
  return c;
}

TrainOptions options(const fs::path& out) {
  TrainOptions o;
  o.out_dir = out.string();
  o.progress = false;
  o.config_yaml = "tiny";
  return o;
}

std::vector<torch::Tensor> weights_of(const std::string& snapshot) {
  std::vector<torch::Tensor> w;
  for (const auto& p : load_snapshot(snapshot).net->parameters()) w.push_back(p.detach().clone());
  return w;
}

bool same(const std::vector<torch::Tensor>& a, const std::vector<torch::Tensor>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!torch::equal(a[i], b[i])) return false;
  return true;
}

}  // namespace

TEST(Loss, ValueAndGradientMatchAFloat64Reference) {
  // Every NLL mode (joint, the means detached from the NLL, beta-NLL) on
  // either residual (each channel; the phase direction's component) against
  // its value and gradient written out per pixel in float64.
  for (const std::string residual : {"channels", "phase"})
    for (const std::string mode : {"joint", "detached_mean", "beta_nll"}) {
      SCOPED_TRACE(residual + " " + mode);
      torch::manual_seed(2);
      const int B = 2, H = 5, W = 6;
      auto pred = (torch::randn({B, 4, H, W}) * 0.5).requires_grad_(true);
      const auto target = torch::randn({B, 2, H, W}) * 0.3;
      auto mask = (torch::rand({B, 1, H, W}) > 0.3).to(torch::kFloat32);
      LossOptions lo;
      lo.nll = mode;
      lo.nll_residual = residual;
      lo.beta_nll_exponent = 0.7;
      const double beta = 0.04;
      const LossTerms t = hsu_loss(pred, target, mask, lo, beta);
      t.loss.backward();
      const auto P = pred.detach().to(torch::kFloat64), T = target.to(torch::kFloat64), M = mask.to(torch::kFloat64);
      double loss = 0, mse_sum = 0, nll_sum = 0;
      std::vector<double> grad(static_cast<std::size_t>(B * 4 * H * W), 0.0);
      const auto at = [&](int b, int c, int y, int x) { return ((b * 4 + c) * H + y) * W + x; };
      for (int b = 0; b < B; ++b) {
        double n = 0, mse = 0, nll = 0;
        for (int y = 0; y < H; ++y)
          for (int x = 0; x < W; ++x) n += M[b][0][y][x].item<double>();
        for (int y = 0; y < H; ++y)
          for (int x = 0; x < W; ++x) {
            if (M[b][0][y][x].item<double>() == 0) continue;
            double mu[2], r[2], ls[2], s2[2], dls_draw[2];
            for (int v = 0; v < 2; ++v) {
              mu[v] = P[b][v][y][x].item<double>();
              r[v] = T[b][v][y][x].item<double>() - mu[v];
              const double raw = P[b][2 + v][y][x].item<double>();
              ls[v] = bound(raw, lo.logvar_min, lo.logvar_max);
              s2[v] = std::exp(ls[v]);
              // d ls / d raw, the chain rule through the two softplus bounds.
              const double sig = 1 / (1 + std::exp(-(lo.logvar_max - raw)));
              const double inner = lo.logvar_max - softplus(lo.logvar_max - raw);
              dls_draw[v] = (1 / (1 + std::exp(-(inner - lo.logvar_min)))) * sig;
              mse += r[v] * r[v];
              grad[at(b, v, y, x)] = -2 * r[v] / n / B;
            }
            if (residual == "channels") {
              for (int v = 0; v < 2; ++v) {
                // beta-NLL's per-pixel weight s2^exponent, a constant to the gradient.
                const double w = mode == "beta_nll" ? std::pow(s2[v], lo.beta_nll_exponent) : 1.0;
                nll += w * (r[v] * r[v] / (2 * s2[v]) + 0.5 * ls[v]);
                const double dmu_nll = mode == "detached_mean" ? 0.0 : w * (-r[v] / s2[v]);
                grad[at(b, v, y, x)] += beta * dmu_nll / n / B;
                grad[at(b, 2 + v, y, x)] = beta * w * (0.5 - r[v] * r[v] / (2 * s2[v])) / n / B * dls_draw[v];
              }
            } else {
              // The residual across the phasor's direction u (a constant) and
              // its variance: a = -(r_N u_D - r_D u_N), s2_a = u_D^2 s2_N + u_N^2 s2_D.
              const double len = std::sqrt(mu[0] * mu[0] + mu[1] * mu[1]);
              const double u_n = mu[0] / len, u_d = mu[1] / len;
              const double a = -(r[0] * u_d - r[1] * u_n);
              const double s2_a = u_d * u_d * s2[0] + u_n * u_n * s2[1];
              const double w = mode == "beta_nll" ? std::pow(s2_a, lo.beta_nll_exponent) : 1.0;
              nll += w * (a * a / (2 * s2_a) + 0.5 * std::log(s2_a));
              const double dnll_da = mode == "detached_mean" ? 0.0 : w * a / s2_a;
              grad[at(b, 0, y, x)] += beta * dnll_da * u_d / n / B;
              grad[at(b, 1, y, x)] -= beta * dnll_da * u_n / n / B;
              const double dnll_ds2a = w * (0.5 / s2_a - a * a / (2 * s2_a * s2_a));
              grad[at(b, 2, y, x)] = beta * dnll_ds2a * u_d * u_d * s2[0] / n / B * dls_draw[0];
              grad[at(b, 3, y, x)] = beta * dnll_ds2a * u_n * u_n * s2[1] / n / B * dls_draw[1];
            }
          }
        mse_sum += mse / n;
        nll_sum += nll / n;
      }
      loss = (mse_sum + beta * nll_sum) / B;
      EXPECT_NEAR(t.loss.item<double>(), loss, 1e-5 * std::abs(loss));
      EXPECT_NEAR(t.mse.item<double>(), mse_sum / B, 1e-5 * mse_sum / B);
      EXPECT_NEAR(t.nll.item<double>(), nll_sum / B, 1e-5 * std::abs(nll_sum / B) + 1e-7);
      const auto g = pred.grad().to(torch::kFloat64).flatten();
      double worst = 0, scale = 0;
      for (std::size_t i = 0; i < grad.size(); ++i) {
        worst = std::max(worst, std::abs(g[static_cast<int64_t>(i)].item<double>() - grad[i]));
        scale = std::max(scale, std::abs(grad[i]));
      }
      EXPECT_LT(worst, 1e-5 * scale);
    }
  LossOptions bad;
  bad.nll = "robust";
  EXPECT_THROW(bad.Check(), std::runtime_error);
  LossOptions bad_residual;
  bad_residual.nll_residual = "amplitude";
  EXPECT_THROW(bad_residual.Check(), std::runtime_error);
}

TEST(Loss, ThePhaseResidualsVarianceIsThePhaseVarianceOfInference) {
  // Under nll_residual phase the NLL's variance, divided by |mu|^2, is the
  // s2_phi that fpp::phase_variance propagates from the same outputs; and an
  // error of the amplitude alone (along the phasor) costs that NLL nothing
  // more than no error at all, while it raises the per-channel NLL.
  const double len = 0.4, phi = 0.7;
  const float n = static_cast<float>(len * std::sin(phi)), d = static_cast<float>(len * std::cos(phi));
  const float raw_n = std::log(2e-4f), raw_d = std::log(5e-4f);
  auto pred = torch::tensor({n, d, raw_n, raw_d}).view({1, 4, 1, 1});
  // The variances the loss sees, through the log-variance's soft bounds.
  const LossOptions defaults;
  const double s2_n = std::exp(bound(raw_n, defaults.logvar_min, defaults.logvar_max)),
               s2_d = std::exp(bound(raw_d, defaults.logvar_min, defaults.logvar_max));
  const auto mask = torch::ones({1, 1, 1, 1});
  const auto nll_of = [&](const torch::Tensor& target, const std::string& residual) {
    LossOptions lo;
    lo.nll_residual = residual;
    return hsu_loss(pred, target, mask, lo, 0.04).nll.item<double>();
  };
  const auto exact = torch::tensor({n, d}).view({1, 2, 1, 1});
  const auto shorter = exact * 0.9f;  // the same phase, 10% less amplitude
  EXPECT_NEAR(nll_of(shorter, "phase"), nll_of(exact, "phase"), 1e-6);
  EXPECT_GT(nll_of(shorter, "channels") - nll_of(exact, "channels"), 1.0);
  // The NLL with no error is 0.5 log s2_a: recover s2_a and compare.
  const double s2_a = std::exp(2 * nll_of(exact, "phase"));
  const cv::Mat N(1, 1, CV_32F, cv::Scalar(n)), D(1, 1, CV_32F, cv::Scalar(d)), SN(1, 1, CV_32F, cv::Scalar(s2_n)),
      SD(1, 1, CV_32F, cv::Scalar(s2_d));
  const double s2_phi = fpp::phase_variance(N, D, SN, SD).at<float>(0, 0);
  EXPECT_NEAR(s2_a / (len * len), s2_phi, 1e-4 * s2_phi);
  // A phasor of exactly zero, valid or masked, leaves the loss finite.
  auto zero = pred.clone().repeat({1, 1, 1, 2});
  zero.index_put_({0, torch::indexing::Slice(0, 2)}, 0.0f);
  const auto half_mask = torch::tensor({1.0f, 0.0f}).view({1, 1, 1, 2});
  LossOptions phase;
  phase.nll_residual = "phase";
  EXPECT_TRUE(std::isfinite(hsu_loss(zero, torch::zeros({1, 2, 1, 2}), half_mask, phase, 0.04).loss.item<double>()));
  // Analytically: s2_phi = (cos^2 s2_N + sin^2 s2_D) / len^2.
  EXPECT_NEAR(s2_phi, (std::cos(phi) * std::cos(phi) * s2_n + std::sin(phi) * std::sin(phi) * s2_d) / (len * len),
              1e-4 * s2_phi);
}

TEST(Loss, TheLogVarianceHeadStartsAtItsConfiguredBias) {
  TrainConfig c = tiny_config();
  c.loss.logvar_init = -7.0;
  c.epochs = 1;
  c.snapshots = {1};
  c.lr = 1e-12;  // one epoch that does not move the weights measurably
  MemoryData train(8, 16, 1), val(4, 16, 2);
  const fs::path out = tmp("logvar_init");
  train::train(c, train, val, options(out));
  const auto s = train::load_snapshot((out / "snapshots/epoch_0001.pt").string());
  const auto bias = s.net->head->bias.detach().to(torch::kFloat64);
  EXPECT_NEAR(bias[2].item<double>(), -7.0, 1e-6);
  EXPECT_NEAR(bias[3].item<double>(), -7.0, 1e-6);
}

TEST(Loss, TheLogVarianceMultiplierStartsAsTheSameNetworkAndSnapshotsHoldItFolded) {
  // lr ~0: the snapshot is the initial network; with k = 37 it must equal the
  // k = 1 network of the same seed (theta = w / k during training, k theta saved).
  TrainConfig c = tiny_config();
  c.loss.logvar_init = -3.0;
  c.epochs = 1;
  c.snapshots = {1};
  c.lr = 1e-12;
  MemoryData t1(8, 16, 1), v1(4, 16, 2), t2(8, 16, 1), v2(4, 16, 2);
  const fs::path a = tmp("k1"), b = tmp("k37");
  train::train(c, t1, v1, options(a));
  c.logvar_lr_multiplier = 37;
  train::train(c, t2, v2, options(b));
  const auto wa = weights_of((a / "snapshots/epoch_0001.pt").string()),
             wb = weights_of((b / "snapshots/epoch_0001.pt").string());
  ASSERT_EQ(wa.size(), wb.size());
  for (std::size_t i = 0; i < wa.size(); ++i)
    EXPECT_TRUE(torch::allclose(wa[i], wb[i], 1e-5, 1e-7)) << "parameter " << i;
}

TEST(Loss, TheLogVarianceMultiplierMovesTheLogVarianceFaster) {
  // From a variance far above the residuals (logvar -1), the log-variance of
  // the trained network must fall several times further with k = 30 than with
  // the article's k = 1 (Adam moves each parameter by about lr per step).
  auto mean_logvar = [](const fs::path& run) {
    auto s = train::load_snapshot((run / "snapshots/epoch_0004.pt").string());
    s.net->eval();
    MemoryData val(4, 16, 2);
    torch::NoGradGuard ng;
    return s.net->forward(val.input_).slice(1, 2, 4).mean().item<double>();
  };
  TrainConfig c = tiny_config();
  c.loss.logvar_init = -1.0;
  c.loss.beta_warmup_epochs = 0;
  c.lr = 5e-3;
  MemoryData t1(8, 16, 1), v1(4, 16, 2), t2(8, 16, 1), v2(4, 16, 2);
  const fs::path a = tmp("fall_k1"), b = tmp("fall_k30");
  train::train(c, t1, v1, options(a));
  c.logvar_lr_multiplier = 30;
  train::train(c, t2, v2, options(b));
  const double fall1 = -1.0 - mean_logvar(a), fall30 = -1.0 - mean_logvar(b);
  EXPECT_GT(fall30, 0.5);
  EXPECT_GT(fall30, 4 * fall1) << "k = 1 fell " << fall1 << ", k = 30 fell " << fall30;
}

TEST(Loss, RejectsAnImageWithoutValidPixelsAndHandlesTheBaseline) {
  auto mask = torch::ones({2, 1, 4, 4});
  mask[1].zero_();
  EXPECT_THROW(hsu_loss(torch::zeros({2, 4, 4, 4}), torch::zeros({2, 2, 4, 4}), mask, {}, 0.04), std::runtime_error);
  const auto t = hsu_loss(torch::ones({1, 2, 4, 4}), torch::zeros({1, 2, 4, 4}), torch::ones({1, 1, 4, 4}), {}, 0.04);
  EXPECT_NEAR(t.mse.item<double>(), 2.0, 1e-6);
  EXPECT_EQ(t.nll.item<double>(), 0.0);
}

TEST(Loss, BetaWarmsUpLinearly) {
  LossOptions o;
  EXPECT_DOUBLE_EQ(beta_at_epoch(o, 0), 0.0);
  EXPECT_NEAR(beta_at_epoch(o, 15), 0.02, 1e-15);
  EXPECT_DOUBLE_EQ(beta_at_epoch(o, 30), 0.04);
  EXPECT_DOUBLE_EQ(beta_at_epoch(o, 79), 0.04);
}

TEST(Scheduler, MatchesPyTorchsCosineAnnealingWarmRestarts) {
  for (int T_mult : {1, 2}) {
    const int T_0 = 3, iters = 7, epochs = 10;
    const double eta_min = 1e-5, base = 5e-4;
    const std::string cmd = HSURE_PYTHON " " HSURE_SOURCE_DIR "/tests/reference/scheduler_values.py " +
                            std::to_string(T_0) + " " + std::to_string(T_mult) + " 1e-5 5e-4 " + std::to_string(iters) +
                            " " + std::to_string(epochs);
    FILE* pipe = popen(cmd.c_str(), "r");
    ASSERT_NE(pipe, nullptr);
    std::vector<double> expected;
    char line[128];
    while (std::fgets(line, sizeof line, pipe)) expected.push_back(std::atof(line));
    ASSERT_EQ(pclose(pipe), 0);
    ASSERT_EQ(expected.size(), static_cast<std::size_t>(iters * epochs));
    auto p = torch::zeros({1}, torch::requires_grad());
    torch::optim::AdamW opt({p}, torch::optim::AdamWOptions(base));
    CosineAnnealingWarmRestarts sched(opt, T_0, T_mult, eta_min, iters);
    for (std::size_t k = 0; k < expected.size(); ++k) {
      EXPECT_NEAR(opt.param_groups()[0].options().get_lr(), expected[k], 1e-12 * base)
          << "step " << k << " T_mult " << T_mult;
      sched.step();
    }
    // Restoring the step count reproduces the rate.
    const double now = opt.param_groups()[0].options().get_lr();
    opt.param_groups()[0].options().set_lr(base);
    CosineAnnealingWarmRestarts again(opt, T_0, T_mult, eta_min, iters);
    again.restore(sched.steps());
    EXPECT_DOUBLE_EQ(opt.param_groups()[0].options().get_lr(), now);
  }
}

TEST(Scheduler, AFirstLongCycleThenPyTorchsCycles) {
  // first_cycle F: PyTorch's schedule with T_0 = F for the first F epochs,
  // then PyTorch's own T_0 / T_mult schedule restarted at epoch F. Stepped
  // as PyTorch documents (step(epoch + i / iters) after each step), a rate
  // lags its step by one: the first rate of the restarted PyTorch scheduler
  // is its initial one, where the combined schedule still finishes the first
  // cycle, f(F - 1 / iters), written out below.
  const int F = 4, T_0 = 2, iters = 5, epochs = 10;
  const double eta_min = 1e-5, base = 5e-4;
  auto pytorch = [&](int t0, int t_mult, int n_epochs) {
    const std::string cmd = HSURE_PYTHON " " HSURE_SOURCE_DIR "/tests/reference/scheduler_values.py " +
                            std::to_string(t0) + " " + std::to_string(t_mult) + " 1e-5 5e-4 " + std::to_string(iters) +
                            " " + std::to_string(n_epochs);
    std::vector<double> v;
    FILE* pipe = popen(cmd.c_str(), "r");
    char line[128];
    while (pipe && std::fgets(line, sizeof line, pipe)) v.push_back(std::atof(line));
    EXPECT_EQ(pipe ? pclose(pipe) : -1, 0);
    return v;
  };
  for (int T_mult : {1, 2}) {
    std::vector<double> expected = pytorch(F, 1, F);
    const std::vector<double> rest = pytorch(T_0, T_mult, epochs - F);
    expected.insert(expected.end(), rest.begin(), rest.end());
    expected[F * iters] = eta_min + (base - eta_min) * (1 + std::cos(M_PI * (F - 1.0 / iters) / F)) / 2;
    ASSERT_EQ(expected.size(), static_cast<std::size_t>(iters * epochs));
    auto p = torch::zeros({1}, torch::requires_grad());
    torch::optim::AdamW opt({p}, torch::optim::AdamWOptions(base));
    CosineAnnealingWarmRestarts sched(opt, T_0, T_mult, eta_min, iters, F);
    for (std::size_t k = 0; k < expected.size(); ++k) {
      EXPECT_NEAR(opt.param_groups()[0].options().get_lr(), expected[k], 1e-12 * base) << "step " << k;
      sched.step();
    }
  }
}

TEST(Scheduler, RestartsAfterTheFirstCyclePeakAtTheScaledRate) {
  // restart_lr_scale s: the first cycle as without it, every later one with
  // (f - eta_min) scaled by s, so a restart starts at eta_min + s (base -
  // eta_min); with and without a long first cycle, for T_mult 1 and 2.
  const int iters = 5, epochs = 12;
  const double eta_min = 1e-5, base = 5e-4, s = 0.25;
  for (int F : {0, 4})
    for (int T_mult : {1, 2}) {
      const int T_0 = 2;
      auto p = torch::zeros({1}, torch::requires_grad());
      torch::optim::AdamW plain_opt({p}, torch::optim::AdamWOptions(base)),
          scaled_opt({p}, torch::optim::AdamWOptions(base));
      CosineAnnealingWarmRestarts plain(plain_opt, T_0, T_mult, eta_min, iters, F);
      CosineAnnealingWarmRestarts scaled(scaled_opt, T_0, T_mult, eta_min, iters, F, s);
      const int first_cycle_steps = (F > 0 ? F : T_0) * iters;
      int restarts = 0;
      for (int k = 0; k < iters * epochs; ++k) {
        const double a = plain_opt.param_groups()[0].options().get_lr(),
                     b = scaled_opt.param_groups()[0].options().get_lr();
        // The rate of step k is f((k - 1) / iters), one step behind (see above).
        const bool in_first = k <= first_cycle_steps;
        EXPECT_NEAR(b - eta_min, (in_first ? 1.0 : s) * (a - eta_min), 1e-12 * base)
            << "step " << k << " F " << F << " T_mult " << T_mult;
        if (!in_first && std::abs(a - base) < 1e-12 * base) {
          EXPECT_NEAR(b, eta_min + s * (base - eta_min), 1e-12 * base);
          ++restarts;
        }
        if (k > 0) EXPECT_NEAR(scaled.lr_at((k - 1.0) / iters), b, 1e-12 * base);
        plain.step();
        scaled.step();
      }
      EXPECT_GE(restarts, 2) << "F " << F << " T_mult " << T_mult;
    }
  auto p = torch::zeros({1}, torch::requires_grad());
  torch::optim::AdamW opt({p}, torch::optim::AdamWOptions(base));
  for (double bad : {0.0, -0.5, 1.5, std::nan("")})
    EXPECT_THROW(CosineAnnealingWarmRestarts(opt, 2, 1, eta_min, iters, 0, bad), hsure::Error) << bad;
}

TEST(GradScaler, SkipsStepsWithInfOrNanGradientsAndAdaptsTheScale) {
  auto w = torch::ones({3}, torch::requires_grad());
  torch::optim::SGD opt({w}, torch::optim::SGDOptions(0.1));
  GradScaler scaler(true, 1024.0, 2.0, 0.5, 2);
  // A clean step: gradients are unscaled before the update.
  opt.zero_grad();
  scaler.scale(w.sum()).backward();
  EXPECT_DOUBLE_EQ(w.grad()[0].item<double>(), 1024.0);
  scaler.unscale(opt);
  EXPECT_DOUBLE_EQ(w.grad()[0].item<double>(), 1.0);
  EXPECT_TRUE(scaler.step(opt));
  scaler.update();
  EXPECT_NEAR(w[0].item<double>(), 0.9, 1e-7);
  // An inf gradient: no step, scale halved.
  opt.zero_grad();
  scaler.scale(w.sum() * std::numeric_limits<float>::infinity()).backward();
  EXPECT_FALSE(scaler.step(opt));
  scaler.update();
  EXPECT_NEAR(w[0].item<double>(), 0.9, 1e-7);
  EXPECT_DOUBLE_EQ(scaler.scale(), 512.0);
  // NaN too.
  opt.zero_grad();
  scaler.scale(w.sum() * std::nan("")).backward();
  EXPECT_FALSE(scaler.step(opt));
  scaler.update();
  EXPECT_DOUBLE_EQ(scaler.scale(), 256.0);
  // Two clean steps in a row double it.
  for (int i = 0; i < 2; ++i) {
    opt.zero_grad();
    scaler.scale(w.sum()).backward();
    EXPECT_TRUE(scaler.step(opt));
    scaler.update();
  }
  EXPECT_DOUBLE_EQ(scaler.scale(), 512.0);
  GradScaler off(false);
  EXPECT_DOUBLE_EQ(off.scale(), 1.0);
  // Disabled (bf16, fp32), it still skips a step whose gradients are not
  // finite: one inf or NaN element among several parameters, or finite
  // elements whose sum leaves float's range.
  auto a = torch::ones({4}, torch::requires_grad()), b = torch::ones({2, 3}, torch::requires_grad());
  torch::optim::SGD two({a, b}, torch::optim::SGDOptions(0.1));
  const float inf = std::numeric_limits<float>::infinity(), nan = std::nanf(""), huge = 3e38f;
  for (const float bad : {inf, -inf, nan, huge}) {
    two.zero_grad();
    const auto g = torch::ones({2, 3});
    g[1][2] = bad;
    g[0][0] = bad == huge ? huge : 1.f;
    ((a * 2).sum() + (b * g).sum()).backward();
    EXPECT_FALSE(off.step(two)) << bad;
  }
  two.zero_grad();
  ((a * 2).sum() + (b * 3).sum()).backward();
  EXPECT_TRUE(off.step(two));
  EXPECT_NEAR(a[0].item<double>(), 0.8, 1e-7);
  EXPECT_NEAR(b[0][0].item<double>(), 0.7, 1e-7);
}

// Parameters as a network has them: a channels-last 3x3 weight, a
// one-input-channel weight, a bias; and a float64 one the fused loop leaves
// to LibTorch's step.
std::vector<torch::Tensor> optimiser_params(bool with_double) {
  torch::manual_seed(3);
  std::vector<torch::Tensor> ps = {torch::randn({8, 4, 3, 3}).contiguous(at::MemoryFormat::ChannelsLast),
                                   torch::empty({8, 1, 3, 3}, at::MemoryFormat::ChannelsLast).normal_(),
                                   torch::randn({8}), torch::randn({5, 7})};
  if (with_double) ps.push_back(torch::randn({6}, torch::kFloat64));
  for (auto& p : ps) p.requires_grad_(true);
  return ps;
}

void set_gradients(const std::vector<torch::Tensor>& ps, int step) {
  torch::manual_seed(100 + step);
  for (const auto& p : ps) p.mutable_grad() = torch::randn_like(p, at::MemoryFormat::Preserve) * (0.1 * (step + 1));
}

TEST(AdamW, OnePassPerParameterStepsAsLibTorchsAdamWAndKeepsItsCheckpoints) {
  for (const bool with_double : {false, true}) {
    auto ours = optimiser_params(with_double), theirs = optimiser_params(with_double);
    const auto options = torch::optim::AdamWOptions(5e-3).weight_decay(1e-2).betas({0.9, 0.99}).eps(1e-6);
    torch::optim::AdamW a(ours, options), b(theirs, options);
    for (int step = 0; step < 6; ++step) {
      // The schedule changes the learning rate between steps.
      for (auto* opt : {&a, &b}) opt->param_groups()[0].options().set_lr(5e-3 * (1.0 - 0.1 * step));
      set_gradients(ours, step);
      set_gradients(theirs, step);
      adamw_step(a);
      b.step();
    }
    for (std::size_t i = 0; i < ours.size(); ++i) {
      EXPECT_TRUE(torch::allclose(ours[i], theirs[i], 1e-6, 1e-7)) << i << " " << with_double;
      EXPECT_EQ(ours[i].strides(), theirs[i].strides()) << i;
      const auto &sa = adamw_state(a, ours[i]), &sb = adamw_state(b, theirs[i]);
      EXPECT_EQ(sa.step(), 6);
      EXPECT_EQ(sb.step(), 6);
      EXPECT_TRUE(torch::allclose(sa.exp_avg(), sb.exp_avg(), 1e-6, 1e-7)) << i;
      EXPECT_TRUE(torch::allclose(sa.exp_avg_sq(), sb.exp_avg_sq(), 1e-6, 1e-12)) << i;
      // The gradients the step saw are still there.
      EXPECT_TRUE(ours[i].grad().defined()) << i;
    }
    // A checkpoint of our optimiser resumes in LibTorch's and the other way round.
    std::stringstream saved_a, saved_b;
    torch::save(a, saved_a);
    torch::save(b, saved_b);
    auto resumed_ours = optimiser_params(with_double), resumed_theirs = optimiser_params(with_double);
    {
      torch::NoGradGuard ng;
      for (std::size_t i = 0; i < ours.size(); ++i) {
        resumed_ours[i].copy_(theirs[i]);
        resumed_theirs[i].copy_(ours[i]);
      }
    }
    torch::optim::AdamW ra(resumed_ours, options), rb(resumed_theirs, options);
    torch::load(ra, saved_b);
    torch::load(rb, saved_a);
    // (LibTorch's load keeps the new optimiser's learning rate; the trainer's schedule sets it each step.)
    for (auto* opt : {&ra, &rb}) opt->param_groups()[0].options().set_lr(a.param_groups()[0].options().get_lr());
    set_gradients(resumed_ours, 6);
    set_gradients(resumed_theirs, 6);
    set_gradients(ours, 6);
    set_gradients(theirs, 6);
    adamw_step(ra);
    rb.step();
    adamw_step(a);
    b.step();
    for (std::size_t i = 0; i < ours.size(); ++i) {
      EXPECT_TRUE(torch::allclose(resumed_ours[i], theirs[i], 1e-6, 1e-7)) << i;
      EXPECT_TRUE(torch::allclose(resumed_theirs[i], ours[i], 1e-6, 1e-7)) << i;
    }
  }
}

TEST(AdamW, ClippingByTheScalersNormEqualsClipGradNormBitwise) {
  for (const double max_norm : {0.5, 1e3}) {  // clipping and not
    auto ours = optimiser_params(false), theirs = optimiser_params(false);
    set_gradients(ours, 4);
    set_gradients(theirs, 4);
    torch::optim::AdamW a(ours);
    GradScaler off(false);
    off.unscale(a);
    const double expected = torch::nn::utils::clip_grad_norm_(theirs, max_norm);
    EXPECT_EQ(off.grad_norm(), expected);
    clip_gradients(ours, off.grad_norm(), max_norm);
    for (std::size_t i = 0; i < ours.size(); ++i) EXPECT_TRUE(torch::equal(ours[i].grad(), theirs[i].grad())) << i;
  }
}

TEST(Trainer, SnapshotsAtTheConfiguredEpochsAndARunDirectory) {
  MemoryData train(8, 16, 1), val(4, 16, 2);
  const fs::path out = tmp("snapshots");
  const TrainResult r = train::train(tiny_config(), train, val, options(out));
  EXPECT_EQ(r.status, "completed");
  EXPECT_EQ(r.epochs_run, 4);
  EXPECT_EQ(r.snapshots, (std::vector<std::string>{"snapshots/epoch_0002.pt", "snapshots/epoch_0004.pt"}));
  for (const auto& s : r.snapshots) EXPECT_TRUE(fs::exists(out / s));
  EXPECT_TRUE(fs::exists(out / "checkpoints" / "last.pt"));
  EXPECT_TRUE(fs::exists(out / "checkpoints" / "best.pt"));
  const auto run = nlohmann::json::parse(std::ifstream(out / "run.json"));
  EXPECT_EQ(run["status"], "completed");
  EXPECT_EQ(run["snapshots"].size(), 2u);
  int lines = 0;
  std::ifstream jsonl(out / "metrics.jsonl");
  for (std::string l; std::getline(jsonl, l);) {
    const auto j = nlohmann::json::parse(l);
    EXPECT_TRUE(j.contains("val_mse") && j.contains("images_per_second") && j.contains("beta"));
    ++lines;
  }
  EXPECT_EQ(lines, 4);
  const Snapshot s = load_snapshot((out / r.snapshots[1]).string());
  EXPECT_EQ(s.meta["epoch"], 4);
  EXPECT_EQ(s.meta["width"], 4);
  EXPECT_FALSE(s.net->is_training());
  // The snapshot at the bottom of a cycle: lr just before it was near eta_min.
  EXPECT_LT(r.history[1].lr, 5e-4);
}

TEST(Trainer, EarlyStopsAfterPatienceEpochsWithoutImprovement) {
  MemoryData train(4, 16, 1), val(4, 16, 2);
  val.drift = true;  // validation targets move away every epoch: never improves after the first
  TrainConfig c = tiny_config();
  c.epochs = 20;
  c.early_stopping_patience = 3;
  const TrainResult r = train::train(c, train, val, options(tmp("early")));
  EXPECT_EQ(r.status, "early_stopped");
  EXPECT_EQ(r.best_epoch, 1);
  EXPECT_EQ(r.epochs_run, 4);
}

TEST(Trainer, TinyNetworkOverfitsAFewSamples) {
  MemoryData train(4, 32, 3), val(4, 32, 3);
  TrainConfig c = tiny_config();
  c.width = 8;
  c.dropout = 0.0;
  c.epochs = 150;
  c.T_0 = 150;
  c.lr = 3e-3;
  c.snapshots = {};
  c.input_size = {32, 32};
  c.early_stopping_patience = 1000;
  const TrainResult r = train::train(c, train, val, options(tmp("overfit")));
  const double first = r.history.front().mse, last = r.history.back().mse;
  std::printf("overfit: mse %.5f -> %.5f (x%.1f)\n", first, last, first / last);
  EXPECT_GT(first / last, 10.0);
}

TEST(Trainer, KilledAndResumedEqualsUninterruptedAndIsDeterministic) {
  MemoryData a_train(8, 16, 1), a_val(4, 16, 2);
  const fs::path a = tmp("uninterrupted"), b = tmp("resumed"), c2 = tmp("again");
  train::train(tiny_config(), a_train, a_val, options(a));
  // The "killed" run stopped after epoch 2's checkpoint, then resumed.
  TrainConfig short_config = tiny_config();
  short_config.epochs = 2;
  short_config.snapshots = {2};
  MemoryData b_train(8, 16, 1), b_val(4, 16, 2);
  train::train(short_config, b_train, b_val, options(b));
  TrainOptions ro = options(b);
  ro.resume = true;
  const TrainResult rb = train::train(tiny_config(), b_train, b_val, ro);
  EXPECT_EQ(rb.snapshots.size(), 2u);
  EXPECT_TRUE(
      same(weights_of((a / "snapshots/epoch_0004.pt").string()), weights_of((b / "snapshots/epoch_0004.pt").string())));
  EXPECT_TRUE(
      same(weights_of((a / "snapshots/epoch_0002.pt").string()), weights_of((b / "snapshots/epoch_0002.pt").string())));
  // Same seed, same data: bitwise the same network.
  MemoryData c_train(8, 16, 1), c_val(4, 16, 2);
  train::train(tiny_config(), c_train, c_val, options(c2));
  EXPECT_TRUE(same(weights_of((a / "snapshots/epoch_0004.pt").string()),
                   weights_of((c2 / "snapshots/epoch_0004.pt").string())));
}

TEST(Trainer, DivergenceStopsWithAMessageAndKeepsTheLastGoodCheckpoint) {
  MemoryData train(8, 16, 1), val(4, 16, 2);
  train.poison_after = 3;  // NaN inputs from the second epoch on (2 batches per epoch)
  const fs::path out = tmp("diverge");
  try {
    train::train(tiny_config(), train, val, options(out));
    FAIL() << "expected divergence";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("training diverged"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("epoch 2"), std::string::npos) << e.what();
  }
  torch::serialize::InputArchive ar;
  ar.load_from((out / "checkpoints" / "last.pt").string());
  torch::Tensor next;
  ar.read("next_epoch", next);
  EXPECT_EQ(next.item<int64_t>(), 1);
}

TEST(Trainer, ClearErrorsForBadConfigurationAndData) {
  MemoryData train(4, 16, 1), val(4, 16, 2);
  TrainConfig c = tiny_config();
  c.input_size = {32, 32};
  try {
    train::train(c, train, val, options(tmp("size")));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("data.input_size"), std::string::npos);
  }
  train.mask_[2].zero_();
  EXPECT_THROW(train::train(tiny_config(), train, val, options(tmp("mask"))), std::runtime_error);
  EXPECT_THROW(parse_train_config("model: {widht: 3}\n", "inline"), Error);
  EXPECT_THROW(parse_train_config("model: {kind: resnet}\n", "inline"), Error);
  EXPECT_THROW(parse_train_config("precision: {cpu: fp16}\n", "inline"), Error);
  // A snapshot epoch beyond the last epoch would silently never be taken.
  try {
    parse_train_config("train: {epochs: 3, snapshots: [2, 4]}\n", "short.yaml");
    ADD_FAILURE() << "a snapshot beyond train.epochs was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("train.snapshots lists epoch 4 but train.epochs is 3"), std::string::npos)
        << e.what();
  }
  // An unknown key's message names the file and lists every valid key of its
  // section, including those the file does not set.
  try {
    parse_train_config("train: {epochs: 3, snapshots: [3], acumulation: 2}\n", "typo.yaml");
    ADD_FAILURE() << "a misspelt key was accepted";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("typo.yaml"), std::string::npos) << m;
    EXPECT_NE(m.find("'train.acumulation'"), std::string::npos) << m;
    for (const char* key : {"accumulation", "batch_size", "early_stopping_patience", "seed"})
      EXPECT_NE(m.find(key), std::string::npos) << key << " missing from: " << m;
  }
  // A value of the wrong type names the file and the key.
  try {
    parse_train_config("train: {epochs: many}\n", "types.yaml");
    ADD_FAILURE() << "a wrongly typed value was accepted";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("types.yaml"), std::string::npos) << m;
    EXPECT_NE(m.find("'train.epochs'"), std::string::npos) << m;
  }
  const TrainConfig paper = load_train_config(HSURE_SOURCE_DIR "/configs/paper.yaml");
  EXPECT_EQ(paper.width, 64);
  EXPECT_EQ(paper.epochs, 80);
  EXPECT_EQ(paper.snapshots, (std::vector<int>{20, 40, 60, 80}));
  EXPECT_EQ(paper.input_size, (std::vector<int>{912, 912}));
  // The YAML written with a run reads back to the same configuration.
  const TrainConfig demo =
      load_train_config(HSURE_SOURCE_DIR "/configs/cpu-demo.yaml", {"train.epochs=7", "train.snapshots=[5, 7]"});
  EXPECT_EQ(to_yaml(parse_train_config(to_yaml(demo), "round trip")), to_yaml(demo));
  EXPECT_EQ(demo.epochs, 7);
  // The docs table lists exactly the keys the written configuration holds.
  const TrainConfig defaults;
  EXPECT_EQ(hsure::test::yaml_keys(to_yaml(defaults)),
            hsure::test::documented_keys(HSURE_SOURCE_DIR "/docs/training.md", {"Configurations"}));
}

TEST(Trainer, TheFlipAlongTheFringesMirrorsAboutHalfTheExamplesWholeAndKeepsThePhase) {
  // Phase down the image (rows): the fringes run along the width (dim 3).
  MemoryData data(64, 16, 3);
  std::vector<int64_t> all(64);
  std::iota(all.begin(), all.end(), 0);
  const Batch original = data.get(all);
  Batch b = original;
  torch::manual_seed(11);
  flip_along_fringes(b, 3);
  int flipped = 0;
  for (int64_t i = 0; i < 64; ++i) {
    const bool same = torch::equal(b.input[i], original.input[i]);
    const bool mirrored = torch::equal(b.input[i], original.input[i].flip({2}));
    ASSERT_TRUE(same != mirrored) << "example " << i << " is neither itself nor its mirror image";
    // Targets and mask follow their input.
    EXPECT_TRUE(torch::equal(b.target[i], mirrored ? original.target[i].flip({2}) : original.target[i]));
    EXPECT_TRUE(torch::equal(b.mask[i], mirrored ? original.mask[i].flip({2}) : original.mask[i]));
    flipped += mirrored;
  }
  // Binomial(64, 1/2): 32 +- 4; outside [16, 48] has probability below 1e-4.
  EXPECT_GT(flipped, 16);
  EXPECT_LT(flipped, 48);
  // Along the fringes the phase of each row is unchanged: atan2 of the
  // mirrored targets equals the original phase row by row.
  const auto phase = [](const torch::Tensor& t) { return torch::atan2(t.select(1, 0), t.select(1, 1)); };
  const auto row_phase = [&](const torch::Tensor& t) { return phase(t).mean(2); };
  EXPECT_TRUE(torch::allclose(row_phase(b.target), row_phase(original.target), 1e-5, 1e-5));
  // Data that cannot say where its fringes run refuse the option.
  MemoryData val(4, 16, 2);
  TrainConfig c = tiny_config();
  c.flip_along_fringes = true;
  try {
    train::train(c, data, val, options(tmp("flip")));
    ADD_FAILURE() << "a flip with an unknown fringe direction was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("train.flip_along_fringes"), std::string::npos) << e.what();
  }
}

namespace {

// "section.key" -> the line to_yaml writes for it.
std::map<std::string, std::string> written_keys(const std::string& yaml) {
  std::map<std::string, std::string> keys;
  std::istringstream in(yaml);
  std::string line, section;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    if (line[0] != ' ') {
      section = line.substr(0, line.find(':'));
    } else {
      const auto start = line.find_first_not_of(' ');
      keys[section + "." + line.substr(start, line.find(':') - start)] = line;
    }
  }
  return keys;
}

}  // namespace

TEST(Config, EveryKeyTheWriterWritesIsReadBackAndDocumented) {
  const TrainConfig defaults;
  const std::string base = to_yaml(defaults);
  const auto keys = written_keys(base);
  // The docs table (docs/training.md) lists exactly the keys of the writer.
  std::ifstream doc(std::string(HSURE_SOURCE_DIR) + "/docs/training.md");
  std::set<std::string> documented;
  const std::regex key("`([a-z_]+\\.[A-Za-z_0-9]+)`");
  bool in_table = false;  // the table under "| key | default (paper) | meaning |"
  for (std::string line; std::getline(doc, line);) {
    if (line.rfind("| key | default", 0) == 0) in_table = true;
    if (line.rfind("|", 0) != 0) in_table = false;
    if (!in_table || line.rfind("| `", 0) != 0) continue;
    const std::string cell = line.substr(0, line.find('|', 1));
    for (std::sregex_iterator it(cell.begin(), cell.end(), key), end; it != end; ++it) documented.insert((*it)[1]);
  }
  std::set<std::string> written;
  for (const auto& [k, line] : keys) written.insert(k);
  EXPECT_EQ(written, documented) << "docs/training.md's key table and to_yaml disagree";
  // Each key changed alone comes back changed, and nothing else does: the
  // reader reads every key the writer writes (a --resume restores all of them).
  const std::map<std::string, std::string> other = {{"model.kind", "unet"},
                                                    {"model.width", "8"},
                                                    {"model.depth", "3"},
                                                    {"model.dropout", "0.2"},
                                                    {"model.upsample", "transposed"},
                                                    {"loss.alpha", "0.5"},
                                                    {"loss.beta_max", "0.05"},
                                                    {"loss.beta_warmup_epochs", "7"},
                                                    {"loss.logvar_min", "-15"},
                                                    {"loss.logvar_max", "3"},
                                                    {"loss.logvar_init", "-4"},
                                                    {"loss.nll", "beta_nll"},
                                                    {"loss.beta_nll_exponent", "0.25"},
                                                    {"loss.nll_residual", "phase"},
                                                    {"optim.lr", "0.001"},
                                                    {"optim.weight_decay", "0.001"},
                                                    {"optim.grad_clip_norm", "2"},
                                                    {"optim.logvar_lr_multiplier", "7"},
                                                    {"schedule.T_0", "5"},
                                                    {"schedule.T_mult", "2"},
                                                    {"schedule.eta_min", "0.0001"},
                                                    {"schedule.first_cycle_epochs", "9"},
                                                    {"schedule.restart_lr_scale", "0.25"},
                                                    {"train.epochs", "81"},
                                                    {"train.batch_size", "2"},
                                                    {"train.accumulation", "3"},
                                                    {"train.early_stopping_patience", "9"},
                                                    {"train.snapshots", "[20, 80]"},
                                                    {"train.seed", "9"},
                                                    {"train.flip_along_fringes", "true"},
                                                    {"precision.cpu", "bf16"},
                                                    {"precision.cuda", "bf16"},
                                                    {"precision.channels_last", "false"},
                                                    {"data.input_size", "[64, 96]"},
                                                    {"data.cache_mb", "512"}};
  for (const auto& [k, line] : keys) {
    ASSERT_TRUE(other.count(k)) << "give the new key " << k << " another valid value in this test";
    const std::string changed = to_yaml(parse_train_config(base, "base", {k + "=" + other.at(k)}));
    EXPECT_EQ(to_yaml(parse_train_config(changed, "changed")), changed) << k;
    const auto back = written_keys(changed);
    for (const auto& [k2, line2] : keys)
      if (k2 == k)
        EXPECT_NE(back.at(k2), line2) << k << " was not read back";
      else
        EXPECT_EQ(back.at(k2), line2) << "changing " << k << " changed " << k2;
  }
}

TEST(Config, AFrequencysSectionChangesOnlyItsNetworkAndAnExplicitSetStillWins) {
  const std::string file =
      "train: {epochs: 10, snapshots: [5, 10]}\n"
      "schedule: {T_0: 5}\n"
      "per_frequency:\n"
      "  high: {train: {epochs: 20, snapshots: [10, 20]}, schedule: {first_cycle_epochs: 10}}\n"
      "  low: {model: {width: 8}}\n";
  const TrainConfig high = parse_train_config(file, "f.yaml", {}, "high");
  EXPECT_EQ(high.epochs, 20);
  EXPECT_EQ(high.snapshots, (std::vector<int>{10, 20}));
  EXPECT_EQ(high.first_cycle_epochs, 10);
  EXPECT_EQ(high.T_0, 5);  // the file's, where the section is silent
  EXPECT_EQ(high.width, TrainConfig().width);
  const TrainConfig mid = parse_train_config(file, "f.yaml", {}, "mid");
  EXPECT_EQ(mid.epochs, 10);
  EXPECT_EQ(mid.first_cycle_epochs, TrainConfig().first_cycle_epochs);
  EXPECT_EQ(parse_train_config(file, "f.yaml", {}, "low").width, 8);
  EXPECT_EQ(to_yaml(parse_train_config(file, "f.yaml")), to_yaml(mid));
  // The written configuration is the resolved one, with no section left.
  EXPECT_EQ(to_yaml(high).find("per_frequency"), std::string::npos);
  EXPECT_EQ(to_yaml(parse_train_config(to_yaml(high), "written")), to_yaml(high));
  // A --set of a key wins over the section; --set per_frequency.* edits it.
  const TrainConfig short_high = parse_train_config(file, "f.yaml", {"train.epochs=4", "train.snapshots=[4]"}, "high");
  EXPECT_EQ(short_high.epochs, 4);
  EXPECT_EQ(short_high.snapshots, (std::vector<int>{4}));
  EXPECT_EQ(short_high.first_cycle_epochs, 10);
  EXPECT_EQ(parse_train_config(file, "f.yaml", {"per_frequency.high.model.width=12"}, "high").width, 12);
  EXPECT_EQ(parse_train_config(file, "f.yaml", {"per_frequency.mid.model.width=12"}, "mid").width, 12);
  // A misspelt key under another frequency's section is refused too, with the section named.
  try {
    parse_train_config(file + "  mid: {train: {epoch: 3}}\n", "f.yaml", {}, "high");
    ADD_FAILURE() << "a misspelt key under per_frequency.mid was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("per_frequency.mid"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("train.epoch"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parse_train_config(file + "  hihg: {train: {epochs: 3}}\n", "f.yaml", {}, "high"), Error);
  EXPECT_THROW(parse_train_config("per_frequency: [high]\n", "f.yaml", {}, "high"), Error);
  EXPECT_THROW(parse_train_config("per_frequency: {high: 3}\n", "f.yaml", {}, "high"), Error);
  // Our recipe: the high frequency trains longer, the others as the file says.
  const TrainConfig recipe_high = load_train_config(HSURE_SOURCE_DIR "/configs/cpu-accuracy.yaml", {}, "high");
  const TrainConfig recipe_mid = load_train_config(HSURE_SOURCE_DIR "/configs/cpu-accuracy.yaml", {}, "mid");
  EXPECT_GT(recipe_high.epochs, recipe_mid.epochs);
  EXPECT_EQ(recipe_high.snapshots.back(), recipe_high.epochs);
  EXPECT_EQ(recipe_mid.snapshots.back(), recipe_mid.epochs);
  EXPECT_EQ(recipe_high.lr, recipe_mid.lr);
}
