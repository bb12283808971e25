#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <numeric>
#include <random>

#include "eval/evaluate.h"
#include "eval/metrics.h"
#include "util/error.h"

using namespace hsure::eval;
namespace fpp = hsure::fpp;

TEST(Metrics, CorrelationsAgainstHandComputedValues) {
  // x = 1..5, y = 2, 4, 5, 4, 5: Pearson 0.7745966692 (by hand: sxy 6, sxx 10, syy 6.8... -> 6 / sqrt(10 * 6))
  const std::vector<double> x = {1, 2, 3, 4, 5}, y = {2, 4, 5, 4, 5};
  EXPECT_NEAR(pearson(x, y), 6.0 / std::sqrt(10.0 * 6.0), 1e-12);
  // Ranks of y with ties: 1, 2.5, 4.5, 2.5, 4.5 -> Spearman = pearson(1..5, ranks).
  EXPECT_NEAR(spearman(x, y), pearson(x, {1, 2.5, 4.5, 2.5, 4.5}), 1e-12);
  EXPECT_NEAR(spearman({1, 2, 3}, {10, 200, 3000}), 1.0, 1e-12);
  EXPECT_NEAR(spearman({1, 2, 3}, {3, 2, 1}), -1.0, 1e-12);
}

// The metrics that walk the pixels in sorted order (ranks, reliability, ENCE
// bins, sparsification) against their definitions computed by brute force,
// on values with many ties, negative values and both zeros.
TEST(Metrics, SortedMetricsMatchTheirBruteForceDefinitions) {
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<int> level(-40, 40);
  const int n = 1500;
  std::vector<double> x(n), y(n), r(n), sigma(n);
  for (int i = 0; i < n; ++i) {
    x[i] = 0.25 * level(rng);  // ~80 distinct values: every value tied many times
    y[i] = i % 7 == 0 ? (i % 2 ? -0.0 : 0.0) : 1e-3 * level(rng);
    r[i] = 0.01 * level(rng);
    sigma[i] = 0.05 + 0.01 * std::abs(level(rng));  // ties too
  }
  // Ranks by their definition: 1 + the number below + half the number of the others tied.
  const auto brute_ranks = [](const std::vector<double>& v) {
    std::vector<double> rk(v.size());
    for (std::size_t i = 0; i < v.size(); ++i) {
      double below = 0, tied = 0;
      for (double w : v) {
        below += w < v[i];
        tied += w == v[i];
      }
      rk[i] = 1 + below + 0.5 * (tied - 1);
    }
    return rk;
  };
  EXPECT_NEAR(spearman(x, y), pearson(brute_ranks(x), brute_ranks(y)), 1e-12);
  EXPECT_NEAR(spearman(y, x), spearman(x, y), 1e-12);

  const auto m = uncertainty_metrics(r, sigma);
  std::vector<double> abs_r(n);
  for (int i = 0; i < n; ++i) abs_r[i] = std::abs(r[i]);
  EXPECT_NEAR(m.spearman, pearson(brute_ranks(sigma), brute_ranks(abs_r)), 1e-12);
  // Reliability: the fraction of |r| / sigma at or below each level's quantile, counted directly.
  for (std::size_t k = 1; k + 1 < m.levels.size(); ++k) {
    const double q = normal_quantile(0.5 * (1 + m.levels[k]));
    int inside = 0;
    for (int i = 0; i < n; ++i) inside += abs_r[i] / sigma[i] <= q;
    EXPECT_DOUBLE_EQ(m.observed[k], static_cast<double>(inside) / n) << "level " << m.levels[k];
  }
  // The oracle's sparsification: removing the largest errors first depends
  // only on the values removed, so it is the same for every order of ties.
  std::vector<double> sorted = abs_r;
  std::sort(sorted.begin(), sorted.end(), std::greater<>());
  const double full = std::accumulate(sorted.begin(), sorted.end(), 0.0) / n;
  for (std::size_t k = 0; k < m.fractions.size(); ++k) {
    const auto removed = static_cast<std::size_t>(std::floor(m.fractions[k] * n));
    const double rest = std::accumulate(sorted.begin() + static_cast<std::ptrdiff_t>(removed), sorted.end(), 0.0);
    EXPECT_NEAR(m.oracle[k], rest / (n - removed) / full, 1e-12);
  }
  // ENCE where every sigma differs (no tie crosses a bin's edge): bins of the sorted sigma by hand.
  std::vector<double> s_distinct(n);
  for (int i = 0; i < n; ++i) s_distinct[i] = 0.05 + 1e-4 * ((i * 37) % n);
  std::vector<int> idx(n);
  std::iota(idx.begin(), idx.end(), 0);
  std::sort(idx.begin(), idx.end(), [&](int a, int b) { return s_distinct[a] < s_distinct[b]; });
  UncertaintyOptions o;
  double ence = 0;
  for (int b = 0; b < o.ence_bins; ++b) {
    double mv = 0, mse = 0;
    const int lo = n * b / o.ence_bins, hi = n * (b + 1) / o.ence_bins;
    for (int k = lo; k < hi; ++k) {
      mv += s_distinct[idx[k]] * s_distinct[idx[k]];
      mse += r[idx[k]] * r[idx[k]];
    }
    ence += std::abs(std::sqrt(mv / (hi - lo)) - std::sqrt(mse / (hi - lo))) / std::sqrt(mv / (hi - lo));
  }
  EXPECT_NEAR(uncertainty_metrics(r, s_distinct, o).ence, ence / o.ence_bins, 1e-12);
  // A residual that is not finite is refused, not sorted.
  std::vector<double> bad = r;
  bad[3] = NAN;
  EXPECT_THROW(uncertainty_metrics(bad, sigma), hsure::Error);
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
  EXPECT_THROW(uncertainty_metrics({1, 2}, {1, 0}), hsure::Error);
}

TEST(Metrics, IntervalRecalibrationIsExactOnAKnownSet) {
  // |r| / sigma = 1, 2, ..., 100 (sigma varying): the p-quantile is 100 p.
  std::vector<double> r, s;
  for (int k = 1; k <= 100; ++k) {
    const double sigma = 0.5 + 0.01 * k;
    s.push_back(sigma);
    r.push_back((k % 2 ? 1.0 : -1.0) * k * sigma);
  }
  const IntervalRecalibration recal = IntervalRecalibration::Fit(r, s, 99);
  ASSERT_EQ(recal.levels.size(), 99u);
  for (int k = 1; k <= 99; ++k) EXPECT_DOUBLE_EQ(recal.z[k - 1], k) << k;
  EXPECT_DOUBLE_EQ(recal.multiplier(0.5), 50.0);
  EXPECT_DOUBLE_EQ(recal.multiplier(0.505), 50.5);
  EXPECT_DOUBLE_EQ(recalibrated_coverage(recal, r, s, 0.3), 0.3);
  const IntervalRecalibration back = IntervalRecalibration::FromJson(recal.to_json());
  EXPECT_EQ(back.z, recal.z);
}

TEST(Metrics, IntervalRecalibrationFixesEveryLevelOfHeavyTailedErrors) {
  // Laplace errors with a known scale per pixel: a Gaussian sigma of the
  // right variance covers too much at 1 sigma and too little at 2; the
  // intervals fitted on one half hold their levels on the other half.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  auto draw = [&](std::vector<double>& r, std::vector<double>& s, int n) {
    for (int i = 0; i < n; ++i) {
      const double sigma = 0.01 + 0.1 * u(rng);
      const double e = -std::log(1.0 - u(rng)) / std::sqrt(2.0);  // Laplace with unit variance
      s.push_back(sigma);
      r.push_back((u(rng) < 0.5 ? -e : e) * sigma);
    }
  };
  std::vector<double> r_fit, s_fit, r_test, s_test;
  draw(r_fit, s_fit, 200000);
  draw(r_test, s_test, 200000);
  const UncertaintyMetrics raw = uncertainty_metrics(r_test, s_test);
  EXPECT_GT(raw.coverage_1sigma, 0.72);  // Laplace: 1 - exp(-sqrt 2) = 0.757
  EXPECT_LT(raw.coverage_2sigma, 0.95);  // 1 - exp(-2 sqrt 2) = 0.941
  const IntervalRecalibration recal = IntervalRecalibration::Fit(r_fit, s_fit);
  for (double p : {0.1, 0.5, 0.682689492137, 0.9, 0.954499736104})
    EXPECT_NEAR(recalibrated_coverage(recal, r_test, s_test, p), p, 0.004) << p;
  const auto m = recalibrated_interval_metrics(recal, r_test, s_test);
  EXPECT_NEAR(m["coverage_1sigma"].get<double>(), 0.682689492137, 0.004);
  EXPECT_NEAR(m["coverage_2sigma"].get<double>(), 0.954499736104, 0.004);
  EXPECT_LT(m["mace"].get<double>(), 0.004);
  // The 1-sigma multiplier of a unit-variance Laplace: -ln(1 - 0.6827) / sqrt 2.
  EXPECT_NEAR(recal.multiplier(0.682689492137), -std::log(1 - 0.682689492137) / std::sqrt(2.0), 0.01);
}

TEST(Metrics, WrappedSecondMomentMatchesQuadratureOfTheWrappedNormal) {
  // Independent truth: Simpson's rule over (-pi, pi] of theta^2 times the
  // wrapped normal density, summed over 61 images (beyond 9 sigma at s2 = 400).
  const auto quadrature = [](double s2) {
    const double sigma = std::sqrt(s2);
    const int n = 20000;
    const double h = 2 * M_PI / n;
    double sum = 0;
    for (int i = 0; i <= n; ++i) {
      const double t = -M_PI + i * h;
      double density = 0;
      for (int k = -30; k <= 30; ++k) {
        const double x = (t + 2 * M_PI * k) / sigma;
        density += std::exp(-0.5 * x * x) / (sigma * std::sqrt(2 * M_PI));
      }
      sum += (i == 0 || i == n ? 1 : (i % 2 ? 4 : 2)) * t * t * density;
    }
    return sum * h / 3;
  };
  for (double s2 : {0.05, 0.3, 0.999, 1.0, 2.0, 10.0, 400.0})
    EXPECT_NEAR(wrapped_second_moment(s2), quadrature(s2), 1e-9 * quadrature(s2)) << s2;
  // Limits: the plain variance for small s2 (the images are ~e^-(pi^2/2 s2)
  // away), a uniform phase's pi^2/3 for large.
  for (double s2 : {1e-8, 1e-4, 1e-2}) EXPECT_NEAR(wrapped_second_moment(s2), s2, 1e-12 * s2) << s2;
  EXPECT_EQ(wrapped_second_moment(0), 0);
  EXPECT_NEAR(wrapped_second_moment(1e4), M_PI * M_PI / 3, 1e-12);
  EXPECT_THROW(wrapped_second_moment(-1), hsure::Error);
}

TEST(Metrics, VarianceScaleIsExactOnAKnownSet) {
  // r_i^2 = m(c0 s2_i) for every pixel: mean(m(c0 s2)) = mean(r^2) exactly,
  // so the fit is c0, from variances well below 1 rad^2 to near-uniform ones.
  const double c0 = 0.37;
  std::vector<double> r, s2;
  for (int k = 0; k < 200; ++k) {
    s2.push_back(1e-4 * std::pow(10.0, 5.0 * k / 199));
    r.push_back((k % 2 ? 1.0 : -1.0) * std::sqrt(wrapped_second_moment(c0 * s2.back())));
  }
  EXPECT_NEAR(fit_variance_scale(r, s2), c0, 1e-9);
  // Small variances: the linear fit mean(r^2) / mean(s2).
  std::vector<double> rs, s2s;
  double r2 = 0, v = 0;
  for (int k = 1; k <= 100; ++k) {
    s2s.push_back(1e-5 * k);
    rs.push_back(0.001 * std::sin(k));
    r2 += rs.back() * rs.back();
    v += s2s.back();
  }
  const double linear = r2 / v;
  EXPECT_NEAR(fit_variance_scale(rs, s2s), linear, 1e-6 * linear);
  // Residuals of a uniform phase or worse: no scale reaches them, and every
  // variance is scaled to a uniform phase's.
  EXPECT_GE(fit_variance_scale({M_PI, -M_PI, 3.0}, {0.1, 0.1, 0.1}) * 0.1, 200.0);
  EXPECT_THROW(fit_variance_scale({0.1}, {0.0}), hsure::Error);
}

TEST(Metrics, VarianceMapIsExactOnKnownSets) {
  // 400 pixels, variances log-spaced over 1e-4 .. 1e-2 rad^2 and given in a
  // shuffled order; with r_i^2 = m(c(s2_i) s2_i) each bin's fit is exact.
  std::vector<double> s2;
  for (int k = 0; k < 400; ++k) s2.push_back(1e-4 * std::pow(100.0, k / 399.0));
  std::shuffle(s2.begin(), s2.end(), std::mt19937(3));
  const auto residuals = [&](auto c) {
    std::vector<double> r;
    for (std::size_t i = 0; i < s2.size(); ++i)
      r.push_back((i % 2 ? 1.0 : -1.0) * std::sqrt(wrapped_second_moment(c(s2[i]) * s2[i])));
    return r;
  };
  // One scale for every pixel: every bin finds it, and one bin is fit_variance_scale.
  const auto flat = residuals([](double) { return 0.37; });
  const fpp::VarianceMap one = fit_variance_map(flat, s2, 4);
  ASSERT_EQ(one.scale.size(), 4u);
  for (double c : one.scale) EXPECT_NEAR(c, 0.37, 1e-9);
  EXPECT_NEAR(fit_variance_map(flat, s2, 1).scale.at(0), fit_variance_scale(flat, s2), 1e-12);
  // c = 2 on the lower half of the variances and 5 on the upper (c s2 rises):
  // four bins, two each side, their knots at the bins' mean variances.
  const auto step = residuals([](double v) { return v < 1e-3 ? 2.0 : 5.0; });
  const fpp::VarianceMap m = fit_variance_map(step, s2, 4);
  std::vector<double> sorted = s2;
  std::sort(sorted.begin(), sorted.end());
  ASSERT_EQ(m.scale.size(), 4u);
  for (int b = 0; b < 4; ++b) {
    double mean = 0;
    for (int k = 100 * b; k < 100 * (b + 1); ++k) mean += sorted[k] / 100;
    EXPECT_NEAR(m.s2_phi[b], mean, 1e-15);
    EXPECT_NEAR(m.scale[b], b < 2 ? 2.0 : 5.0, 1e-9);
  }
  // Between knots log c is linear in log s2; beyond them c is constant.
  EXPECT_NEAR(m.scale_at(std::sqrt(m.s2_phi[1] * m.s2_phi[2])), std::sqrt(10.0), 1e-12);
  EXPECT_EQ(m.scale_at(1e-9), m.scale.front());
  EXPECT_NEAR(m.scale_at(1e-9), 2.0, 1e-9);
  EXPECT_EQ(m.scale_at(1.0), m.scale.back());
  // c = 1e-6 / s2^2 makes c s2 fall as s2 rises: every bin is pooled into one
  // scale, that of fit_variance_scale over all pixels.
  const auto falling = residuals([](double v) { return 1e-6 / (v * v); });
  const fpp::VarianceMap pooled = fit_variance_map(falling, s2, 8);
  const double all = fit_variance_scale(falling, s2);
  for (double c : pooled.scale) EXPECT_NEAR(c, all, 1e-9 * all);
  // Random residuals: the calibrated variance c(s2) s2 never falls.
  std::mt19937 rng(7);
  std::normal_distribution<double> g;
  std::vector<double> noisy;
  for (double v : s2) noisy.push_back(g(rng) * std::sqrt(v) * (1 + 3 * std::abs(g(rng))));
  const fpp::VarianceMap mono = fit_variance_map(noisy, s2, 20);
  double last = 0;
  for (int k = 0; k <= 1000; ++k) {
    const double v = 1e-5 * std::pow(1e4, k / 1000.0), calibrated = mono.scale_at(v) * v;
    EXPECT_GE(calibrated, last * (1 - 1e-12)) << v;
    last = calibrated;
  }
  // A bin of zero residuals is pooled; all zero, or no bin, is an error.
  std::vector<double> zero_low = step;
  for (std::size_t i = 0; i < s2.size(); ++i)
    if (s2[i] < 2e-4) zero_low[i] = 0;
  EXPECT_GT(fit_variance_map(zero_low, s2, 20).scale.front(), 0);
  EXPECT_THROW(fit_variance_map(std::vector<double>(s2.size(), 0.0), s2, 4), hsure::Error);
  EXPECT_THROW(fit_variance_map(flat, s2, 0), hsure::Error);
}

TEST(Metrics, HeightStepModelIsExactWhereEveryResidualIsItsVariance) {
  // r^2 = exp(a + b log s2 + c log(g + g0)) at every pixel: the NLL's gradient
  // mean((1 - r^2 exp(-t)) x) is then zero at the true (a, b, c), its only
  // minimum, whatever the sets of s2 and g.
  const double a = -0.7, b = 0.6, c = 0.9;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  const int n = 501;
  std::vector<double> s2(n), g(n), r(n);
  for (int i = 0; i < n; ++i) {
    s2[i] = std::exp(-9 + 6 * u(rng));
    g[i] = u(rng) < 0.3 ? 0.0 : 4 * u(rng) * u(rng);
  }
  std::vector<double> sorted = g;
  std::sort(sorted.begin(), sorted.end());
  const double g0 = sorted[n / 2];
  for (int i = 0; i < n; ++i)
    r[i] = (i % 2 ? -1 : 1) * std::exp(0.5 * (a + b * std::log(s2[i]) + c * std::log(g[i] + g0)));
  const fpp::HeightStepModel m = fit_height_step_model(r, s2, g);
  EXPECT_DOUBLE_EQ(m.g0_mm, g0);
  EXPECT_NEAR(m.a, a, 1e-8);
  EXPECT_NEAR(m.b, b, 1e-8);
  EXPECT_NEAR(m.c, c, 1e-8);
  for (int i = 0; i < n; i += 50) EXPECT_NEAR(m.apply(s2[i], g[i]) / (r[i] * r[i]), 1.0, 1e-7);
  // Every g the same: no height-step term, and (a, b) still exact.
  std::vector<double> flat(n, 0.5), r_flat(n);
  for (int i = 0; i < n; ++i) r_flat[i] = std::exp(0.5 * (a + b * std::log(s2[i])));
  const fpp::HeightStepModel mf = fit_height_step_model(r_flat, s2, flat);
  EXPECT_EQ(mf.c, 0.0);
  EXPECT_NEAR(mf.a, a, 1e-8);
  EXPECT_NEAR(mf.b, b, 1e-8);
  EXPECT_THROW(fit_height_step_model(std::vector<double>(n, 0.0), s2, g), hsure::Error);
  EXPECT_THROW(fit_height_step_model(r, s2, std::vector<double>(n - 1, 1.0)), hsure::Error);
  std::vector<double> negative = g;
  negative[3] = -1;
  EXPECT_THROW(fit_height_step_model(r, s2, negative), hsure::Error);
}

TEST(Metrics, HeightStepModelRecoversTheVarianceOfGaussianResiduals) {
  // Residuals drawn from the model itself: the fit converges on its
  // parameters as the sample grows (200,000 pixels: standard errors of about
  // 0.015 for a, which shares much with b since log s2 is far from 0, and
  // 0.003-0.006 for b and c; the bounds are 4 of them).
  const double a = 0.4, b = 0.8, c = 1.2;
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> z(0, 1);
  const int n = 200000;
  std::vector<double> s2(n), g(n), r(n);
  for (int i = 0; i < n; ++i) {
    s2[i] = std::exp(-8 + 5 * u(rng));
    g[i] = 3 * u(rng) * u(rng) * u(rng);
  }
  std::vector<double> sorted = g;
  std::nth_element(sorted.begin(), sorted.begin() + n / 2, sorted.end());
  const double g0 = sorted[n / 2];
  for (int i = 0; i < n; ++i) r[i] = z(rng) * std::exp(0.5 * (a + b * std::log(s2[i]) + c * std::log(g[i] + g0)));
  const fpp::HeightStepModel m = fit_height_step_model(r, s2, g);
  EXPECT_NEAR(m.a, a, 0.06);
  EXPECT_NEAR(m.b, b, 0.015);
  EXPECT_NEAR(m.c, c, 0.025);
}

TEST(Metrics, EventProbabilityOnAHandComputedSet) {
  // Events at p = 0.35 and 0.8, none at 0.1 and 0.4: of the four (event,
  // non-event) pairs the event has the higher p in three.
  const auto m = event_probability_metrics({0.1, 0.4, 0.35, 0.8}, {false, false, true, true});
  EXPECT_EQ(m.n, 4u);
  EXPECT_EQ(m.events, 2u);
  EXPECT_DOUBLE_EQ(m.observed_rate, 0.5);
  EXPECT_DOUBLE_EQ(m.mean_probability, 0.4125);
  EXPECT_DOUBLE_EQ(m.brier, (0.01 + 0.16 + 0.4225 + 0.04) / 4);
  EXPECT_DOUBLE_EQ(m.auroc, 0.75);
  EXPECT_DOUBLE_EQ(m.flagged, 0.25);
  EXPECT_DOUBLE_EQ(m.precision, 1.0);
  EXPECT_DOUBLE_EQ(m.recall, 0.5);
  EXPECT_DOUBLE_EQ(m.unflagged_rate, 1.0 / 3);
  EXPECT_TRUE(std::isnan(event_probability_metrics({0.9, 0.8}, {true, false}).unflagged_rate));
  EXPECT_DOUBLE_EQ(event_probability_metrics({0.1, 0.2, 0.7, 0.9}, {false, false, true, true}).auroc, 1.0);
  EXPECT_DOUBLE_EQ(event_probability_metrics({0.1, 0.2, 0.7, 0.9}, {true, true, false, false}).auroc, 0.0);
  EXPECT_DOUBLE_EQ(event_probability_metrics({0.3, 0.3, 0.3}, {true, false, false}).auroc, 0.5);
  const auto none = event_probability_metrics({0.1, 0.2}, {false, false});
  EXPECT_TRUE(std::isnan(none.auroc) && std::isnan(none.recall) && std::isnan(none.precision));
  EXPECT_THROW(event_probability_metrics({0.1, 1.5}, {false, true}), hsure::Error);
  EXPECT_THROW(event_probability_metrics({0.1, NAN}, {false, true}), hsure::Error);
  EXPECT_THROW(event_probability_metrics({0.1}, {false, true}), hsure::Error);
  EXPECT_THROW(event_probability_metrics({}, {}), hsure::Error);
}

TEST(Metrics, EventProbabilityAurocIsThePairCountAndRightProbabilitiesAreCalibrated) {
  // Events drawn with the stated probability: on average the observed rate is
  // the mean probability and the Brier score is mean(p (1 - p)); the AUROC is
  // the brute-force count over all pairs, ties one half.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<double> p;
  std::vector<bool> y;
  double p_var = 0;
  for (int i = 0; i < 20000; ++i) {
    p.push_back(std::round(u(rng) * 20) / 20);  // ties on purpose
    y.push_back(u(rng) < p.back());
    p_var += p.back() * (1 - p.back());
  }
  const auto m = event_probability_metrics(p, y);
  const double n = static_cast<double>(p.size()), sd_rate = std::sqrt(p_var) / n;
  EXPECT_NEAR(m.observed_rate, m.mean_probability, 4 * sd_rate);
  EXPECT_NEAR(m.brier, p_var / n, 0.01);
  std::vector<double> pos, neg;
  for (std::size_t i = 0; i < p.size(); ++i) (y[i] ? pos : neg).push_back(p[i]);
  double wins = 0;
  for (double a : pos)
    for (double b : neg) wins += a > b ? 1.0 : a == b ? 0.5 : 0.0;
  EXPECT_NEAR(m.auroc, wins / (static_cast<double>(pos.size()) * neg.size()), 1e-12);
}

// report.md lists the recalibrated intervals' coverages where a method has
// them (what meets the coverage targets when the errors are heavy-tailed),
// with report.json's numbers, and no such table where none has them.
TEST(Report, ListsTheRecalibratedIntervalsOfTheMethodsThatHaveThem) {
  const nlohmann::json none = nullptr;
  const nlohmann::json phi = {{"spearman", 0.5},
                              {"pearson", none},
                              {"nll", none},
                              {"coverage_1sigma", 0.8},
                              {"coverage_2sigma", 0.97},
                              {"mace", none},
                              {"miscalibration_area", none},
                              {"ence", none},
                              {"ause", none}};
  auto frequency = [&](const char* name, bool interval) {
    nlohmann::json f = {{"name", name}, {"wrapped_phase_mae_rad", 0.1}, {"uncertainty", {{"phi", phi}}}};
    if (interval)
      f["uncertainty"]["phi_interval_recalibrated"] = {
          {"coverage_1sigma", 0.68712}, {"coverage_2sigma", 0.95049}, {"mace", 0.01234}};
    return f;
  };
  auto method = [&](const char* name, nlohmann::json frequencies) {
    return nlohmann::json{{"name", name},          {"frequencies", frequencies}, {"unwrapped_phase_mae_rad", 0.2},
                          {"height_mae_mm", 0.05}, {"height_rmse_mm", 0.3},      {"fringe_order_error_rate", 0.004},
                          {"coverage", 0.99}};
  };
  nlohmann::json report = {{"dataset", "d.h5"}, {"reference", "exact"}, {"ence_bins", 10}};
  report["methods"] = {method("raw", {frequency("high", false), frequency("low", false)}),
                       method("recalibrated", {frequency("high", true), frequency("low", false)})};
  const std::string md = format_report(report);
  EXPECT_NE(md.find("## Recalibrated intervals"), std::string::npos) << md;
  EXPECT_NE(md.find("| recalibrated | high | 0.687 | 0.950 | 0.012 |\n"), std::string::npos) << md;
  EXPECT_EQ(md.find("| recalibrated | low | 0.687"), std::string::npos) << md;
  EXPECT_EQ(md.find("| raw | high | 0.687"), std::string::npos) << md;

  report["methods"].erase(1);
  EXPECT_EQ(format_report(report).find("## Recalibrated intervals"), std::string::npos);
}
