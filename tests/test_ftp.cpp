#include <gtest/gtest.h>

#include <cmath>

#include "data/rig.h"
#include "fpp/ftp.h"
#include "fpp/tpu.h"
#include "synthetic_rig.h"

using namespace hsure;
using namespace hsure::fpp;

namespace {

// Documented in docs/ftp.md: the noise-free tilted-plane accuracy we guarantee.
constexpr double kHighMaeBoundRad = 0.015;
constexpr double kMidMaeBoundRad = 0.06;

struct Scene {
  cv::Mat hfcf;                     // camera frame, CV_32F
  std::vector<cv::Mat> true_phase;  // absolute phase per frequency
  FtpOptions options;
};

// A plane tilted by ~6 and ~4 degrees, 10 mm above the reference plane, seen
// by the synthetic rig; the camera frame is the projected HFCF, unquantised.
Scene tilted_plane() {
  const auto rig = data::RigConfig::Load(HSURE_SOURCE_DIR "/configs/rigs/cpu-128.yaml");
  const FringeSet& set = rig.fringes;
  const Calibration calib = test::make_rig({128, 128}, {set.projector_width, set.projector_height});
  const Hfcf hfcf(set);
  Scene s;
  s.hfcf = cv::Mat(128, 128, CV_32F);
  for (std::size_t i = 0; i < set.num_frequencies(); ++i) s.true_phase.emplace_back(128, 128, CV_32F);
  cv::Mat xp(128, 128, CV_64F), yp(128, 128, CV_64F);
  for (int v = 0; v < 128; ++v)
    for (int u = 0; u < 128; ++u) {
      const cv::Vec3d X = test::ray_plane(calib, u, v, 0.1, -0.07, 10.0);
      const cv::Point2d p = calib.projector.project(X);
      xp.at<double>(v, u) = p.x;
      yp.at<double>(v, u) = p.y;
      s.hfcf.at<float>(v, u) = static_cast<float>(hfcf.at(p.x, p.y));
      for (std::size_t i = 0; i < set.num_frequencies(); ++i)
        s.true_phase[i].at<float>(v, u) = static_cast<float>(set.phase_at(i, p.y));
    }
  // Local frequencies at the image centre, as a user reads them off the calibration.
  const double dxdu = (xp.at<double>(64, 65) - xp.at<double>(64, 63)) / 2;
  const double dydv = (yp.at<double>(65, 64) - yp.at<double>(63, 64)) / 2;
  s.options = FtpOptions::FromFringeSet(set, 1.0);
  for (std::size_t i = 0; i < set.num_frequencies(); ++i) {
    s.options.carrier_cycles_per_px[i] = std::abs(dxdu) / set.carrier_periods_px[i];
    s.options.modulation_cycles_per_px[i] = std::abs(dydv) * set.fringe_counts[i] / set.phase_length();
  }
  s.options.sideband = dydv > 0 ? 1 : -1;
  return s;
}

double interior_wrapped_mae(const cv::Mat& est, const cv::Mat& truth, int border) {
  double sum = 0;
  int n = 0;
  for (int y = border; y < est.rows - border; ++y)
    for (int x = border; x < est.cols - border; ++x) {
      sum += std::abs(std::remainder(est.at<float>(y, x) - truth.at<float>(y, x), 2 * M_PI));
      ++n;
    }
  return sum / n;
}

}  // namespace

TEST(Ftp, TiltedPlaneHighAndMidPhaseWithinTheDocumentedBound) {
  const Scene s = tilted_plane();
  const FtpResult r = ftp(s.hfcf, s.options);
  ASSERT_EQ(r.wrapped.size(), 3u);
  // The mid band-pass is ~3 bins wide along the phase axis, i.e. ~40 px of
  // spatial support: within that distance of the frame edge its phase is
  // biased by the non-periodic border, so the bound holds on the centre.
  const int border = 32;
  const double high = interior_wrapped_mae(r.wrapped[0], s.true_phase[0], border);
  const double mid = interior_wrapped_mae(r.wrapped[1], s.true_phase[1], border);
  const double low = interior_wrapped_mae(r.wrapped[2], s.true_phase[2], border);
  std::printf("FTP tilted plane, wrapped-phase MAE (rad): high %.4f mid %.4f low %.4f\n", high, mid, low);
  EXPECT_LT(high, kHighMaeBoundRad);
  EXPECT_LT(mid, kMidMaeBoundRad);
  // Carriers are found near the expected positions.
  for (std::size_t i = 0; i < 3; ++i)
    EXPECT_NEAR(r.carrier_found_cycles_per_px[i], s.options.carrier_cycles_per_px[i], 2.0 / 128);
}

TEST(Ftp, WrongSidebandGivesTheConjugatePhase) {
  Scene s = tilted_plane();
  s.options.sideband = -s.options.sideband;
  const FtpResult r = ftp(s.hfcf, s.options);
  cv::Mat neg = -s.true_phase[0];
  EXPECT_LT(interior_wrapped_mae(r.wrapped[0], neg, 32), kHighMaeBoundRad);
}
