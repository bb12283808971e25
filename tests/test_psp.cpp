#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "fpp/psp.h"
#include "util/error.h"

using namespace hsure;
using namespace hsure::fpp;

namespace {
// Float frames A + B cos(phi - 2 pi m / M) with phi covering (-pi, pi] and B varying.
struct Fringes {
  cv::Mat phi, B;
  std::vector<cv::Mat> frames;
};
Fringes make(int M, double A = 120.0) {
  Fringes f;
  const int H = 24, W = 32;
  f.phi = cv::Mat(H, W, CV_64F);
  f.B = cv::Mat(H, W, CV_64F);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      f.phi.at<double>(y, x) = -M_PI + 1e-3 + (2 * M_PI - 2e-3) * (y * W + x) / (H * W - 1.0);
      f.B.at<double>(y, x) = 20.0 + 80.0 * x / (W - 1.0);
    }
  for (int m = 0; m < M; ++m) {
    cv::Mat I(H, W, CV_32F);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        I.at<float>(y, x) =
            static_cast<float>(A + f.B.at<double>(y, x) * std::cos(f.phi.at<double>(y, x) - 2 * M_PI * m / M));
    f.frames.push_back(I);
  }
  return f;
}
}  // namespace

TEST(Psp, RecoversPhaseBelow1e5RadForEveryStepCount) {
  for (int M = 3; M <= 12; ++M) {
    const Fringes f = make(M);
    const PspResult r = psp(f.frames);
    double max_err = 0, max_b_err = 0;
    for (int y = 0; y < f.phi.rows; ++y)
      for (int x = 0; x < f.phi.cols; ++x) {
        const double d = std::remainder(r.phase.at<float>(y, x) - f.phi.at<double>(y, x), 2 * M_PI);
        max_err = std::max(max_err, std::abs(d));
        max_b_err = std::max(max_b_err, std::abs(r.modulation.at<float>(y, x) - f.B.at<double>(y, x)));
      }
    EXPECT_LT(max_err, 1e-5) << "M = " << M;
    EXPECT_LT(max_b_err, 1e-3) << "M = " << M;
  }
}

TEST(Psp, NormalisedTargetsAreBSinAndBCosInFullScaleUnits) {
  for (int M : {3, 6, 9}) {
    const Fringes f = make(M);
    const PspResult r = psp(f.frames, 255.0);
    for (int y = 0; y < f.phi.rows; y += 5)
      for (int x = 0; x < f.phi.cols; x += 7) {
        const double b = f.B.at<double>(y, x) / 255.0, p = f.phi.at<double>(y, x);
        EXPECT_NEAR(r.n_star.at<float>(y, x), b * std::sin(p), 1e-6);
        EXPECT_NEAR(r.d_star.at<float>(y, x), b * std::cos(p), 1e-6);
        EXPECT_NEAR(r.N.at<float>(y, x), M * f.B.at<double>(y, x) / 2 * std::sin(p), 1e-3);
      }
  }
}

TEST(Psp, TargetsDoNotDependOnBitDepthOrOffset) {
  const Fringes f = make(6, 30.0);
  std::vector<cv::Mat> f16;
  for (const auto& m : f.frames) {
    cv::Mat t;
    m.convertTo(t, CV_32F, 257.0);  // 8-bit scale -> 16-bit scale
    f16.push_back(t);
  }
  const PspResult a = psp(f.frames, 255.0), b = psp(f16, 65535.0);
  EXPECT_LT(cv::norm(a.n_star, b.n_star, cv::NORM_INF), 1e-6);
  EXPECT_LT(cv::norm(a.d_star, b.d_star, cv::NORM_INF), 1e-6);
}

TEST(Psp, AmplitudeMaskThresholdsModulation) {
  const Fringes f = make(4);
  const cv::Mat mask = amplitude_mask(psp(f.frames), 50.0 / 255.0);
  int on = 0;
  for (int x = 0; x < f.B.cols; ++x) {
    const double B = f.B.at<double>(3, x);
    if (std::abs(B - 50.0) > 1e-3) {
      EXPECT_EQ(mask.at<uchar>(3, x) != 0, B > 50.0) << "B = " << B;
    }
    on += mask.at<uchar>(3, x) != 0;
  }
  EXPECT_GT(on, 0);
  EXPECT_LT(on, f.B.cols);
}

TEST(Psp, BadInputGetsClearErrors) {
  Fringes f = make(3);
  EXPECT_THROW(psp({f.frames[0], f.frames[1]}), Error);
  std::vector<cv::Mat> wrong = f.frames;
  wrong[1] = cv::Mat::zeros(5, 5, CV_32F);
  EXPECT_THROW(psp(wrong), Error);
  wrong = f.frames;
  wrong[2] = f.frames[2].clone();
  wrong[2].at<float>(1, 1) = NAN;
  try {
    psp(wrong);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("NaN"), std::string::npos);
  }
}
