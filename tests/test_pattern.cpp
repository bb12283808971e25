#include <gtest/gtest.h>

#include <cmath>

#include "fpp/pattern.h"
#include "util/error.h"

using namespace hsure;
using namespace hsure::fpp;

namespace {
FringeSet small_set() {
  FringeSet s;
  s.projector_width = 40;
  s.projector_height = 50;
  s.fringe_counts = {10, 5, 1};
  s.carrier_periods_px = {4, 6, 9};
  return s;
}
}  // namespace

TEST(Pattern, HfcfMatchesTheArticleFormulaOnEveryPixel) {
  const FringeSet s = small_set();
  const cv::Mat img = Hfcf(s).render();
  ASSERT_EQ(img.rows, 50);
  ASSERT_EQ(img.cols, 40);
  // Independent evaluation: sum_i (a + b cos(2 pi f_mod y)) cos(2 pi f_car x), min-max to 255.
  cv::Mat raw(50, 40, CV_64F);
  for (int y = 0; y < 50; ++y)
    for (int x = 0; x < 40; ++x) {
      double v = 0;
      for (int i = 0; i < 3; ++i)
        v += (0.5 + 0.5 * std::cos(2 * M_PI * (s.fringe_counts[i] / 50.0) * y)) *
             std::cos(2 * M_PI * x / s.carrier_periods_px[i]);
      raw.at<double>(y, x) = v;
    }
  double lo, hi;
  cv::minMaxLoc(raw, &lo, &hi);
  double max_err = 0;
  for (int y = 0; y < 50; ++y)
    for (int x = 0; x < 40; ++x)
      max_err = std::max(max_err, std::abs(img.at<float>(y, x) - 255.0 * (raw.at<double>(y, x) - lo) / (hi - lo)));
  EXPECT_LT(max_err, 1e-3);
  double mn, mx;
  cv::minMaxLoc(img, &mn, &mx);
  EXPECT_NEAR(mn, 0.0, 1e-3);
  EXPECT_NEAR(mx, 255.0, 1e-3);
}

TEST(Pattern, TermsSumToTheCompositeAndColumnsAxisTransposes) {
  FringeSet s = small_set();
  const Hfcf h(s);
  for (double x : {0.0, 3.3, 17.0})
    for (double y : {0.0, 11.5, 49.0}) {
      double sum = h.offset();
      for (std::size_t i = 0; i < 3; ++i) sum += h.term(i, x, y);
      EXPECT_NEAR(sum, h.at(x, y), 1e-9);
    }
  FringeSet t = s;
  t.axis = PhaseAxis::Cols;
  std::swap(t.projector_width, t.projector_height);
  const cv::Mat a = Hfcf(s).render(), b = Hfcf(t).render();
  EXPECT_LT(cv::norm(a, cv::Mat(b.t()), cv::NORM_INF), 1e-3);
}

TEST(Pattern, PspFramesUseShiftsTwoPiMOverM) {
  const FringeSet s = small_set();
  const auto frames = render_psp(s, 1);
  ASSERT_EQ(frames.size(), 6u);
  for (int m = 0; m < 6; ++m) {
    const double y = 7, expected = 255 * (0.5 + 0.5 * std::cos(2 * M_PI * 5 * y / 50 - 2 * M_PI * m / 6));
    EXPECT_NEAR(frames[m].at<float>(7, 3), expected, 1e-3);
  }
}

TEST(Pattern, CheckRejectsInconsistentSets) {
  FringeSet s = small_set();
  s.fringe_counts = {10, 5, 2};
  EXPECT_THROW(s.Check(), Error);
  s = small_set();
  s.carrier_periods_px = {6, 4, 9};
  EXPECT_THROW(s.Check(), Error);
  s = small_set();
  s.psp_steps = {9, 2, 6};
  EXPECT_THROW(s.Check(), Error);
  s = small_set();
  s.carrier_periods_px = {4, 6};
  EXPECT_THROW(s.Check(), Error);
}
