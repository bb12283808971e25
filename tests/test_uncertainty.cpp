#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "fpp/uncertainty.h"
#include "util/error.h"

using namespace hsure;
using namespace hsure::fpp;

namespace {
// T snapshots' outputs of H x W pixels drawn from `seed`: means 0.3 + 0.1 g and
// log-variances max(-16, log_s2_mean + log_s2_sd g), g standard normal.
struct Outputs {
  std::vector<cv::Mat> mu, log_s2;
};
Outputs random_outputs(unsigned seed, int T, int H, int W, double log_s2_mean, double log_s2_sd) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  Outputs o;
  for (int t = 0; t < T; ++t) {
    cv::Mat m(H, W, CV_32F), l(H, W, CV_32F);
    for (int i = 0; i < H * W; ++i) {
      m.at<float>(i) = static_cast<float>(0.3 + 0.1 * g(rng));
      l.at<float>(i) = static_cast<float>(std::max(-16.0, log_s2_mean + log_s2_sd * g(rng)));
    }
    o.mu.push_back(m);
    o.log_s2.push_back(l);
  }
  return o;
}
}  // namespace

TEST(Uncertainty, EnsembleStatisticsMatchAFloat64Reference) {
  const int T = 4, H = 6, W = 5;
  const auto [mu, ls] = random_outputs(3, T, H, W, -6.0, 1.0);
  const EnsembleStats s = ensemble(mu, ls);
  for (int i = 0; i < H * W; ++i) {
    double mean = 0, data = 0, model = 0;
    for (int t = 0; t < T; ++t) {
      mean += double(mu[t].at<float>(i)) / T;
      data += std::exp(double(ls[t].at<float>(i))) / T;
    }
    for (int t = 0; t < T; ++t) model += std::pow(double(mu[t].at<float>(i)) - mean, 2) / T;
    EXPECT_NEAR(s.mean.at<float>(i), mean, 1e-6);
    EXPECT_NEAR(s.s2_data.at<float>(i) / data, 1.0, 1e-5);
    EXPECT_NEAR(s.s2_model.at<float>(i) / model, 1.0, 1e-4);
    EXPECT_NEAR(s.s2_total.at<float>(i) / (data + model), 1.0, 1e-4);
  }
}

TEST(Uncertainty, PrecisionWeightedEnsembleIsTheMixtureOfItsWeights) {
  // Against a float64 reference of the mixture with weights 1 / s2_t: its
  // mean, the weighted mean of the variances, the weighted spread of the
  // means. Log-variances down to the head's bound (-16) and one pixel at the
  // baseline's -1e30 (no variance: equal weights).
  const int T = 4, H = 5, W = 7;
  auto [mu, ls] = random_outputs(5, T, H, W, -7.0, 3.0);
  for (auto& l : ls) l.at<float>(0) = -1e30F;
  const EnsembleStats s = ensemble(mu, ls, EnsembleWeights::kPrecision);
  for (int i = 0; i < H * W; ++i) {
    double sum = 0, mean = 0, data = 0, model = 0;
    std::vector<double> w(T);
    for (int t = 0; t < T; ++t) sum += w[t] = i == 0 ? 1.0 : std::exp(-double(ls[t].at<float>(i)));
    for (int t = 0; t < T; ++t) {
      w[t] /= sum;
      mean += w[t] * mu[t].at<float>(i);
      data += w[t] * (i == 0 ? 0.0 : std::exp(double(ls[t].at<float>(i))));
    }
    for (int t = 0; t < T; ++t) model += w[t] * std::pow(double(mu[t].at<float>(i)) - mean, 2);
    EXPECT_NEAR(s.mean.at<float>(i), mean, 1e-6) << i;
    if (i > 0) {
      EXPECT_NEAR(s.s2_data.at<float>(i) / data, 1.0, 1e-5) << i;
    }
    EXPECT_NEAR(s.s2_model.at<float>(i) / model, 1.0, 1e-4) << i;
  }
  // Equal variances give the equal-weight ensemble; a common shift of every
  // log-variance moves no weight; the most precise snapshot weighs most.
  std::vector<cv::Mat> same(T, cv::Mat(H, W, CV_32F, cv::Scalar(-5.0))), shifted;
  for (const auto& l : ls) shifted.push_back(l + 2.0);
  const EnsembleStats eq = ensemble(mu, same), pw = ensemble(mu, same, EnsembleWeights::kPrecision),
                      moved = ensemble(mu, shifted, EnsembleWeights::kPrecision);
  for (int i = 1; i < H * W; ++i) {
    EXPECT_NEAR(pw.mean.at<float>(i), eq.mean.at<float>(i), 1e-6);
    EXPECT_NEAR(pw.s2_model.at<float>(i) / eq.s2_model.at<float>(i), 1.0, 1e-4);
    EXPECT_NEAR(moved.mean.at<float>(i), s.mean.at<float>(i), 1e-6);
  }
  std::vector<cv::Mat> two_mu = {cv::Mat(1, 1, CV_64F, cv::Scalar(0.0)), cv::Mat(1, 1, CV_64F, cv::Scalar(1.0))},
                       two_ls = {cv::Mat(1, 1, CV_64F, cv::Scalar(std::log(1e-4))),
                                 cv::Mat(1, 1, CV_64F, cv::Scalar(std::log(3e-4)))};
  EXPECT_NEAR(ensemble(two_mu, two_ls, EnsembleWeights::kPrecision).mean.at<double>(0), 0.25, 1e-12);
  EXPECT_EQ(parse_ensemble_weights("precision"), EnsembleWeights::kPrecision);
  EXPECT_EQ(to_string(parse_ensemble_weights("equal")), "equal");
  EXPECT_THROW(parse_ensemble_weights("inverse"), Error);
}

TEST(Uncertainty, EnsembleWorksOnImageStacks) {
  const int sizes[3] = {2, 3, 4};
  std::vector<cv::Mat> mu = {cv::Mat(3, sizes, CV_64F, cv::Scalar(1.0)), cv::Mat(3, sizes, CV_64F, cv::Scalar(3.0))};
  std::vector<cv::Mat> ls = {cv::Mat(3, sizes, CV_64F, cv::Scalar(0.0)), cv::Mat(3, sizes, CV_64F, cv::Scalar(0.0))};
  const EnsembleStats s = ensemble(mu, ls);
  ASSERT_EQ(s.mean.dims, 3);
  EXPECT_DOUBLE_EQ(s.mean.at<double>(1, 2, 3), 2.0);
  EXPECT_DOUBLE_EQ(s.s2_model.at<double>(1, 2, 3), 1.0);
  EXPECT_DOUBLE_EQ(s.s2_total.at<double>(0, 0, 0), 2.0);
  EXPECT_THROW(ensemble({mu[0]}, ls), Error);
  // Precision weights on a stack: variances 1 and 3 weigh 3/4 and 1/4.
  ls[1] = cv::Mat(3, sizes, CV_64F, cv::Scalar(std::log(3.0)));
  const EnsembleStats p = ensemble(mu, ls, EnsembleWeights::kPrecision);
  ASSERT_EQ(p.mean.dims, 3);
  EXPECT_NEAR(p.mean.at<double>(1, 2, 3), 1.5, 1e-12);
  EXPECT_NEAR(p.s2_data.at<double>(0, 1, 2), 0.75 * 1.0 + 0.25 * 3.0, 1e-12);
  EXPECT_NEAR(p.s2_model.at<double>(1, 0, 3), 0.75 * 0.25 + 0.25 * 2.25, 1e-12);
}

TEST(Uncertainty, PropagatedPhaseVarianceMatchesMonteCarloWithin5Percent) {
  // Several operating points: different angles, radii and anisotropic variances.
  struct Case {
    double N, D, sN, sD;
  };
  const std::vector<Case> cases = {
      {0.3, 0.1, 0.01, 0.02}, {-0.2, -0.25, 0.015, 0.005}, {0.05, -0.4, 0.02, 0.02}, {0.4, 0.0, 0.005, 0.03}};
  cv::Mat N(1, 4, CV_64F), D(1, 4, CV_64F), s2N(1, 4, CV_64F), s2D(1, 4, CV_64F);
  for (int i = 0; i < 4; ++i) {
    N.at<double>(i) = cases[i].N;
    D.at<double>(i) = cases[i].D;
    s2N.at<double>(i) = cases[i].sN * cases[i].sN;
    s2D.at<double>(i) = cases[i].sD * cases[i].sD;
  }
  const cv::Mat s2_phi = phase_variance(N, D, s2N, s2D);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int i = 0; i < 4; ++i) {
    const Case& c = cases[i];
    const double phi0 = std::atan2(c.N, c.D);
    const int n = 400000;
    double sum = 0, sum2 = 0;
    for (int k = 0; k < n; ++k) {
      const double d = std::remainder(std::atan2(c.N + c.sN * g(rng), c.D + c.sD * g(rng)) - phi0, 2 * M_PI);
      sum += d;
      sum2 += d * d;
    }
    const double var = sum2 / n - (sum / n) * (sum / n);
    EXPECT_NEAR(s2_phi.at<double>(i) / var, 1.0, 0.05) << "case " << i;
  }
}

TEST(Uncertainty, PhaseVarianceIsFiniteAtTheOrigin) {
  const cv::Mat z = cv::Mat::zeros(1, 1, CV_32F), v = cv::Mat::ones(1, 1, CV_32F);
  const cv::Mat s = phase_variance(z, z, v, v);
  EXPECT_TRUE(std::isfinite(s.at<float>(0)));
}

TEST(Uncertainty, HeightStepIsTheLargestNeighbourStepWithinTheWindow) {
  // A plane at 1 mm with a 2 mm step between columns 7 and 8, a 0.5 mm
  // step between rows 3 and 4 on the left, and a hole at (10, 2) whose
  // 4 mm value must not count (outside the mask).
  const int H = 12, W = 14;
  cv::Mat h(H, W, CV_32F, cv::Scalar(1.0f)), mask(H, W, CV_8U, cv::Scalar(1));
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      if (x >= 8) h.at<float>(y, x) = 3.0f;
      if (x < 8 && y >= 4) h.at<float>(y, x) = 1.5f;
    }
  h.at<float>(10, 2) = 5.0f;
  mask.at<uchar>(10, 2) = 0;
  h.at<float>(0, 0) = std::numeric_limits<float>::quiet_NaN();  // inside the mask but not finite: no pair
  mask.at<uchar>(0, 0) = 1;
  const cv::Mat g = height_step_mm(h, mask);
  ASSERT_EQ(g.type(), CV_32F);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      // Within 2 px (the 5 x 5 window) of the column step: its 2 mm (rows 0-3) or 1.5 mm (rows 4+).
      double want = 0;
      const bool near_column = x >= 7 - 2 && x <= 8 + 2, near_row = y >= 3 - 2 && y <= 4 + 2 && x <= 7 + 2;
      if (near_row) want = 0.5;
      if (near_column) want = std::max(want, y <= 3 + 2 ? 2.0 : 1.5);
      EXPECT_FLOAT_EQ(g.at<float>(y, x), static_cast<float>(want)) << y << "," << x;
    }
  // A window of 1 is the pixel's own largest step.
  const cv::Mat g1 = height_step_mm(h, mask, 1);
  EXPECT_FLOAT_EQ(g1.at<float>(0, 7), 2.0f);
  EXPECT_FLOAT_EQ(g1.at<float>(0, 6), 0.0f);
  EXPECT_THROW(height_step_mm(h, mask, 4), Error);
  EXPECT_THROW(height_step_mm(h, cv::Mat(H, W, CV_32F), 5), Error);
}

TEST(Uncertainty, HeightStepModelAgainstItsFormula) {
  const HeightStepModel m{0.3, 0.8, 0.5, 0.2};
  EXPECT_NO_THROW(m.Check());
  EXPECT_NEAR(m.apply(1e-3, 1.3), std::exp(0.3 + 0.8 * std::log(1e-3) + 0.5 * std::log(1.5)), 1e-15);
  EXPECT_EQ(HeightStepModel{}.apply(2e-3, 7.0), 2e-3);                       // the identity
  EXPECT_EQ(m.apply(0.0, 1.0), 0.0);                                         // kept as it is
  EXPECT_NEAR(HeightStepModel({0, 1, 1e3, 1}).apply(1e-3, 1e3), 1e4, 1e-6);  // held at 1e4
  EXPECT_THROW((HeightStepModel{0, 1, 0, 0}).Check(), Error);
  EXPECT_THROW((HeightStepModel{std::nan(""), 1, 0, 1}).Check(), Error);
}
