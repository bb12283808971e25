#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "fpp/tpu.h"
#include "util/error.h"

using namespace hsure;
using namespace hsure::fpp;

namespace {
const std::vector<double> kCounts = {64, 8, 1};

// A ramp of the low-frequency absolute phase over [margin, 2 pi - margin],
// wrapped at each frequency, with uniform noise in [-e, e] on every wrapped phase.
struct Ramp {
  std::vector<cv::Mat> truth, wrapped;
};
Ramp make_ramp(double e, unsigned seed, int H = 200, int W = 256) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> noise(-e, e);
  Ramp r;
  const double margin = 0.6;
  for (double F : kCounts) {
    cv::Mat t(H, W, CV_32F), w(H, W, CV_32F);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const double low = margin + (2 * M_PI - 2 * margin) * (y * W + x) / (H * W - 1.0);
        const double Phi = F * low;
        t.at<float>(y, x) = static_cast<float>(Phi);
        w.at<float>(y, x) = static_cast<float>(std::remainder(Phi + (e > 0 ? noise(rng) : 0.0), 2 * M_PI));
      }
    r.truth.push_back(t);
    r.wrapped.push_back(w);
  }
  return r;
}

int order_errors(const TpuResult& res, const Ramp& r) {
  int errors = 0;
  for (int y = 0; y < r.truth[0].rows; ++y)
    for (int x = 0; x < r.truth[0].cols; ++x)
      errors += std::abs(res.absolute[0].at<float>(y, x) - r.truth[0].at<float>(y, x)) > M_PI;
  return errors;
}
}  // namespace

TEST(Tpu, NoiseFreeRampUnwrapsExactlyWithOrders) {
  const Ramp r = make_ramp(0.0, 1);
  const TpuResult res = tpu(r.wrapped, kCounts);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_LT(cv::norm(res.absolute[i], r.truth[i], cv::NORM_INF), 2e-4);
  // k = round((Phi - phi) / 2 pi) against the truth.
  for (int y = 0; y < 200; y += 13)
    for (int x = 0; x < 256; x += 17) {
      const double Phi = r.truth[0].at<float>(y, x), phi = r.wrapped[0].at<float>(y, x);
      EXPECT_EQ(res.order[0].at<int>(y, x), static_cast<int>(std::lround((Phi - phi) / (2 * M_PI))));
    }
  EXPECT_EQ(cv::countNonZero(res.valid), 200 * 256);
}

FringeSet hierarchical(std::vector<double> counts) {
  FringeSet s;
  s.fringe_counts = counts;
  s.psp_steps.assign(counts.size(), 4);
  s.carrier_periods_px.assign(counts.size(), 0.0);
  return s;
}

TEST(Tpu, NoOrderErrorsInsideTheAnalyticBoundAndErrorsBeyondIt) {
  const double bound = unwrap_error_bound(hierarchical(kCounts));
  EXPECT_NEAR(bound, M_PI / 9.0, 1e-12);
  for (unsigned seed = 1; seed <= 3; ++seed) {
    const Ramp inside = make_ramp(0.97 * bound, seed);
    EXPECT_EQ(order_errors(tpu(inside.wrapped, kCounts), inside), 0) << "seed " << seed;
  }
  const Ramp beyond = make_ramp(1.5 * bound, 7);
  const int errors = order_errors(tpu(beyond.wrapped, kCounts), beyond);
  EXPECT_GT(errors, 100);
}

TEST(Tpu, InvalidPixelsAreFlaggedNotGuessed) {
  Ramp r = make_ramp(0.0, 1, 10, 10);
  r.wrapped[1].at<float>(2, 3) = NAN;
  cv::Mat mask(10, 10, CV_8U, cv::Scalar(255));
  mask.at<uchar>(5, 5) = 0;
  const TpuResult res = tpu(r.wrapped, kCounts, mask);
  EXPECT_EQ(res.valid.at<uchar>(2, 3), 0);
  EXPECT_EQ(res.valid.at<uchar>(5, 5), 0);
  EXPECT_TRUE(std::isnan(res.absolute[0].at<float>(2, 3)));
  EXPECT_EQ(res.order[0].at<int>(5, 5), -1);
  EXPECT_EQ(cv::countNonZero(res.valid), 98);
}

TEST(Tpu, RejectsBadFrequencySets) {
  const Ramp r = make_ramp(0.0, 1, 4, 4);
  EXPECT_THROW(tpu(r.wrapped, {64, 8, 2}), Error);
  EXPECT_THROW(tpu(r.wrapped, {8, 64, 1}), Error);
  EXPECT_THROW(tpu({r.wrapped[0], r.wrapped[1]}, kCounts), Error);
}

TEST(Tpu, OrderErrorProbabilityIsTheGaussianTail) {
  const double s2_low = 0.02, s2_high = 0.01;  // ratio 4: sigma_e^2 = 16 * 0.02 + 0.01
  const cv::Mat p = order_error_probability(
      {cv::Mat(1, 1, CV_32F, cv::Scalar(s2_high)), cv::Mat(1, 1, CV_32F, cv::Scalar(s2_low))}, hierarchical({4, 1}));
  EXPECT_NEAR(p.at<float>(0), std::erfc(M_PI / std::sqrt(2 * (16 * s2_low + s2_high))), 1e-6);
}

namespace {
// Periods of 42, 45 and 48 px along a 1920 px phase axis (rows).
FringeSet heterodyne() {
  FringeSet s = hierarchical({1920 / 42.0, 1920 / 45.0, 1920 / 48.0});
  s.unwrapping = Unwrapping::Heterodyne;
  s.projector_height = 1920;
  return s;
}

// Projector rows c in [0, 1920) at random, wrapped phases 2 pi c / P_i plus
// Gaussian noise of sd sigma, one pixel per sample.
struct Samples {
  std::vector<cv::Mat> truth, wrapped;
};
Samples sample_rows(const FringeSet& set, double sigma, int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> row(0.0, set.phase_length());
  std::normal_distribution<double> noise(0.0, sigma);
  Samples s;
  for (std::size_t i = 0; i < set.num_frequencies(); ++i) {
    s.truth.emplace_back(1, n, CV_32F);
    s.wrapped.emplace_back(1, n, CV_32F);
  }
  for (int k = 0; k < n; ++k) {
    const double c = row(rng);
    for (std::size_t i = 0; i < set.num_frequencies(); ++i) {
      const double Phi = set.phase_at(i, c);
      s.truth[i].at<float>(k) = static_cast<float>(Phi);
      s.wrapped[i].at<float>(k) = static_cast<float>(std::remainder(Phi + (sigma > 0 ? noise(rng) : 0.0), 2 * M_PI));
    }
  }
  return s;
}
int order_errors(const TpuResult& r, const Samples& s, std::size_t i = 0) {
  int errors = 0;
  for (int k = 0; k < s.truth[i].cols; ++k)
    errors += !(std::abs(r.absolute[i].at<float>(k) - s.truth[i].at<float>(k)) < M_PI);
  return errors;
}
}  // namespace

TEST(Tpu, HeterodyneChainIsTheSuccessiveBeats) {
  const UnwrapChain c = heterodyne().unwrap_chain();
  // Beats of 630 and 5040 px: 1920 / 630 and 1920 / 5040 periods.
  ASSERT_EQ(c.counts.size(), 3u);
  EXPECT_NEAR(c.counts[0], 1920 / 42.0, 1e-12);
  EXPECT_NEAR(c.counts[1], 1920 / 630.0, 1e-12);
  EXPECT_NEAR(c.counts[2], 1920 / 5040.0, 1e-12);
  EXPECT_EQ(c.weights[2], (std::vector<double>{1, -2, 1}));
  EXPECT_EQ(c.weights[1], (std::vector<double>{1, -1, 0}));
  // Steps of ratio 15 and 8, the coarsest beat carrying 4 e: pi / (8 * 4 + 2).
  EXPECT_NEAR(unwrap_error_bound(heterodyne()), M_PI / 34, 1e-12);
  // The hierarchical chain is the frequencies themselves.
  EXPECT_EQ(hierarchical(kCounts).unwrap_chain().counts, kCounts);
}

TEST(Tpu, HeterodyneSetsUnwrapEveryFrequencyExactlyAndWithinTheirBound) {
  const FringeSet set = heterodyne();
  // Noise-free over the whole axis, the field's start included.
  const Samples clean = sample_rows(set, 0.0, 20000, 1);
  const TpuResult r = unwrap(set, clean.wrapped);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_LT(cv::norm(r.absolute[i], clean.truth[i], cv::NORM_INF), 1e-3) << i;
    EXPECT_EQ(order_errors(r, clean, i), 0) << i;
  }
  // Uniform noise inside the bound never breaks it; beyond, it does.
  const double bound = unwrap_error_bound(set);
  for (unsigned seed = 1; seed <= 3; ++seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> u(-0.97 * bound, 0.97 * bound), beyond(-2 * bound, 2 * bound);
    Samples in = sample_rows(set, 0.0, 20000, seed), out = sample_rows(set, 0.0, 20000, seed);
    for (std::size_t i = 0; i < 3; ++i)
      for (int k = 0; k < 20000; ++k) {
        in.wrapped[i].at<float>(k) += static_cast<float>(u(rng));
        out.wrapped[i].at<float>(k) += static_cast<float>(beyond(rng));
      }
    const TpuResult ri = unwrap(set, in.wrapped);
    for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(order_errors(ri, in, i), 0) << "seed " << seed << " freq " << i;
    EXPECT_GT(order_errors(unwrap(set, out.wrapped), out), 100) << "seed " << seed;
  }
}

TEST(Tpu, HeterodyneOrderErrorProbabilityAgainstMonteCarlo) {
  // Gaussian noise of 0.05 rad on every phase: the steps' errors have sd
  // 0.05 sqrt(14^2 + 15^2) and 0.05 sqrt(7^2 + 15^2 + 8^2); treated as
  // independent they predict 0.28% order errors. The steps share phases,
  // so the true rate is a little lower (0.89x in a 10^6-sample run).
  const FringeSet set = heterodyne();
  const int n = 400000;
  const double s2 = 0.05 * 0.05;
  const Samples s = sample_rows(set, 0.05, n, 5);
  const double observed = static_cast<double>(order_errors(unwrap(set, s.wrapped), s)) / n;
  const std::vector<cv::Mat> var(3, cv::Mat(1, 1, CV_32F, cv::Scalar(s2)));
  const double predicted = order_error_probability(var, set).at<float>(0);
  const double p0 = std::erfc(M_PI / std::sqrt(2 * (14 * 14 + 15 * 15) * s2)),
               p1 = std::erfc(M_PI / std::sqrt(2 * (7 * 7 + 15 * 15 + 8 * 8) * s2));
  EXPECT_NEAR(predicted, 1 - (1 - p0) * (1 - p1), 1e-6);
  EXPECT_GT(observed / predicted, 0.75);
  EXPECT_LT(observed / predicted, 1.02);
}

TEST(Tpu, FringeSetsAreCheckedByTheirScheme) {
  EXPECT_NO_THROW(heterodyne().CheckPhaseShifting());
  // A heterodyne set is not hierarchical: its lowest frequency has 40 periods.
  FringeSet wrong = heterodyne();
  wrong.unwrapping = Unwrapping::Hierarchical;
  try {
    wrong.CheckPhaseShifting();
    ADD_FAILURE() << "accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("heterodyne"), std::string::npos) << e.what();
  }
  // 40 / 45 / 50 px: the second beat has 1.07 periods, not absolute.
  FringeSet wide = heterodyne();
  wide.fringe_counts = {1920 / 40.0, 1920 / 45.0, 1920 / 50.0};
  EXPECT_THROW(wide.CheckPhaseShifting(), Error);
  // 64/8/1 as heterodyne: its last beat has 49 periods.
  FringeSet far = hierarchical(kCounts);
  far.unwrapping = Unwrapping::Heterodyne;
  EXPECT_THROW(far.CheckPhaseShifting(), Error);
  EXPECT_EQ(parse_unwrapping(to_string(Unwrapping::Heterodyne)), Unwrapping::Heterodyne);
  EXPECT_THROW(parse_unwrapping("beats"), Error);
}
