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

TEST(Tpu, NoOrderErrorsInsideTheAnalyticBoundAndErrorsBeyondIt) {
  const double bound = tpu_error_bound(kCounts);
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
