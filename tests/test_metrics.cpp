#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "eval/metrics.h"

using namespace hsure::eval;

TEST(Metrics, CorrelationsAgainstHandComputedValues) {
  // x = 1..5, y = 2, 4, 5, 4, 5: Pearson 0.7745966692 (by hand: sxy 6, sxx 10, syy 6.8... -> 6 / sqrt(10 * 6))
  const std::vector<double> x = {1, 2, 3, 4, 5}, y = {2, 4, 5, 4, 5};
  EXPECT_NEAR(pearson(x, y), 6.0 / std::sqrt(10.0 * 6.0), 1e-12);
  // Ranks of y with ties: 1, 2.5, 4.5, 2.5, 4.5 -> Spearman = pearson(1..5, ranks).
  EXPECT_NEAR(spearman(x, y), pearson(x, {1, 2.5, 4.5, 2.5, 4.5}), 1e-12);
  EXPECT_NEAR(spearman({1, 2, 3}, {10, 200, 3000}), 1.0, 1e-12);
  EXPECT_NEAR(spearman({1, 2, 3}, {3, 2, 1}), -1.0, 1e-12);
}

TEST(Metrics, NormalQuantileIsTheInverseCdf) {
  EXPECT_NEAR(normal_quantile(0.5), 0.0, 1e-12);
  EXPECT_NEAR(normal_quantile(0.8413447460685429), 1.0, 1e-9);
  EXPECT_NEAR(normal_quantile(0.975), 1.959963984540054, 1e-9);
  EXPECT_NEAR(normal_quantile(0.001), -3.090232306167813, 1e-9);
}

TEST(Metrics, ExactGaussiansAreCalibrated) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> us(0.01, 0.2);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<double> r, s;
  for (int i = 0; i < 200000; ++i) {
    s.push_back(us(rng));
    r.push_back(s.back() * g(rng));
  }
  const auto m = uncertainty_metrics(r, s);
  EXPECT_NEAR(m.coverage_1sigma, 0.6826894921, 0.004);
  EXPECT_NEAR(m.coverage_2sigma, 0.9544997361, 0.002);
  EXPECT_LT(m.mace, 0.005);
  EXPECT_LT(m.miscalibration_area, 0.005);
  EXPECT_LT(m.ence, 0.02);
  EXPECT_GT(m.spearman, 0.3);  // |r| grows with sigma on average
  // Mean NLL of exact Gaussians: E[0.5 log(2 pi s2)] + 0.5.
  double expect = 0;
  for (double x : s) expect += 0.5 * std::log(2 * M_PI * x * x) + 0.5;
  EXPECT_NEAR(m.nll, expect / s.size(), 0.01);
  // Twice too confident: coverage drops to P(|z| < 0.5).
  std::vector<double> half = s;
  for (auto& x : half) x *= 0.5;
  EXPECT_NEAR(uncertainty_metrics(r, half).coverage_1sigma, 0.3829249225, 0.004);
  EXPECT_GT(uncertainty_metrics(r, half).ence, 0.9);
}

TEST(Metrics, SparsificationOfAPerfectRankingHasZeroAuse) {
  const std::vector<double> r = {0.1, -0.5, 0.3, 2.0, -0.05, 0.7, 1.1, -0.2};
  std::vector<double> s;
  for (double x : r) s.push_back(std::abs(x) + 1e-3);  // sigma ordered like |r|
  const auto m = uncertainty_metrics(r, s);
  EXPECT_NEAR(m.ause, 0.0, 1e-12);
  EXPECT_EQ(m.sparsification, m.oracle);
  EXPECT_DOUBLE_EQ(m.sparsification[0], 1.0);
  // A reversed ranking is worse than the oracle.
  std::vector<double> rev;
  for (double x : r) rev.push_back(1.0 / (std::abs(x) + 1e-3));
  EXPECT_GT(uncertainty_metrics(r, rev).ause, 0.1);
}

TEST(Metrics, HandComputedCoverageNllAndEnce) {
  // residuals 0.5, -1.5, 2.5, -0.1 with sigma 1: inside 1 sigma: 0.5, -0.1; inside 2 sigma: + -1.5.
  const std::vector<double> r = {0.5, -1.5, 2.5, -0.1}, s = {1, 1, 1, 1};
  UncertaintyOptions o;
  o.ence_bins = 1;
  const auto m = uncertainty_metrics(r, s, o);
  EXPECT_DOUBLE_EQ(m.coverage_1sigma, 0.5);
  EXPECT_DOUBLE_EQ(m.coverage_2sigma, 0.75);
  const double mse = (0.25 + 2.25 + 6.25 + 0.01) / 4;
  EXPECT_NEAR(m.nll, 0.5 * std::log(2 * M_PI) + mse / 2, 1e-12);
  EXPECT_NEAR(m.ence, std::abs(1.0 - std::sqrt(mse)), 1e-12);
  EXPECT_THROW(uncertainty_metrics({1, 2}, {1, 0}), std::invalid_argument);
}
