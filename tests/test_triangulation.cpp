#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <random>

#include "fpp/ply.h"
#include "fpp/triangulation.h"
#include "scratch_dir.h"
#include "synthetic_rig.h"
#include "util/error.h"

using namespace hsure;
using namespace hsure::fpp;

namespace {
const std::filesystem::path kScratch = hsure::test::scratch_dir("hsure_triangulation");

// Random points in a 40 x 40 x 20 mm box around the origin.
std::vector<cv::Vec3d> random_points(int n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> xy(-20, 20), z(-5, 15);
  std::vector<cv::Vec3d> p;
  for (int i = 0; i < n; ++i) p.push_back({xy(rng), xy(rng), z(rng)});
  return p;
}
constexpr double kSceneSizeMm = 40.0;

double round_trip_error(const Calibration& c, const std::vector<cv::Vec3d>& pts) {
  const cv::Matx34d Pc = c.camera.P(), Pp = c.projector.P();
  double worst = 0;
  for (const auto& X : pts) {
    const cv::Point2d uv = c.camera.project(X), pp = c.projector.project(X);
    const double phase = c.absolute_phase(c.axis == PhaseAxis::Rows ? pp.y : pp.x);
    const cv::Vec3d Y = triangulate_point(Pc, Pp, c.axis == PhaseAxis::Rows, uv.x, uv.y, c.projector_coordinate(phase));
    worst = std::max(worst, cv::norm(Y - X));
  }
  return worst;
}
}  // namespace

TEST(Triangulation, RandomPointsRoundTripBelow1e6OfTheSceneSize) {
  Calibration c = test::make_rig();
  EXPECT_LT(round_trip_error(c, random_points(2000, 1)), 1e-6 * kSceneSizeMm);
  c.axis = PhaseAxis::Cols;
  // Column phase needs a baseline along x: move the projector sideways.
  c.projector = test::device({150, 0, 260}, {0, 0, 0}, {0, 1, 0}, 1700, {160, 200});
  EXPECT_LT(round_trip_error(c, random_points(2000, 2)), 1e-6 * kSceneSizeMm);
}

TEST(Triangulation, WholeMapsWithDistortionRecoverTheSurface) {
  Calibration c = test::make_rig();
  c.camera.dist = (cv::Mat_<double>(1, 5) << -0.08, 0.01, 0.0005, -0.0003, 0.0);
  c.projector.dist = (cv::Mat_<double>(1, 5) << 0.05, -0.01, 0.0, 0.0, 0.0);
  // Plane z = 0.1 x - 0.05 y + 3: for every camera pixel, the true point is
  // where the distorted camera ray meets it (found by undistorting the pixel).
  cv::Mat phase(128, 128, CV_32F);
  std::vector<cv::Point2d> pix, und;
  for (int v = 0; v < 128; ++v)
    for (int u = 0; u < 128; ++u) pix.emplace_back(u, v);
  cv::undistortPoints(pix, und, cv::Mat(c.camera.K), c.camera.dist, cv::noArray(), cv::Mat(c.camera.K));
  std::vector<cv::Vec3d> truth;
  for (int i = 0; i < 128 * 128; ++i) {
    const cv::Vec3d X = test::ray_plane(c, und[i].x, und[i].y, 0.1, -0.05, 3.0);
    truth.push_back(X);
    phase.at<float>(i / 128, i % 128) = static_cast<float>(c.absolute_phase(c.projector.project(X).y));
  }
  phase.at<float>(10, 10) = NAN;
  const TriangulationResult r = triangulate(c, phase);
  EXPECT_EQ(r.num_valid, 128 * 128 - 1);
  EXPECT_EQ(r.valid.at<uchar>(10, 10), 0);
  EXPECT_TRUE(std::isnan(r.height_mm.at<float>(10, 10)));
  double worst = 0, worst_h = 0;
  for (int i = 0; i < 128 * 128; ++i) {
    if (i == 10 * 128 + 10) continue;
    const cv::Vec3f p = r.xyz.at<cv::Vec3f>(i / 128, i % 128);
    worst = std::max(worst, cv::norm(cv::Vec3d(p[0], p[1], p[2]) - truth[i]));
    worst_h = std::max(worst_h, std::abs(r.height_mm.at<float>(i / 128, i % 128) - truth[i][2]));
  }
  // float32 phase (~1e-7 relative of ~200 rad) limits this, not the solver.
  EXPECT_LT(worst, 2e-3);
  EXPECT_LT(worst_h, 2e-3);
}

TEST(Triangulation, BadInputGetsClearErrors) {
  const Calibration c = test::make_rig();
  EXPECT_THROW(triangulate(c, cv::Mat::zeros(64, 64, CV_32F)), Error);
  const cv::Mat nan_map(128, 128, CV_32F, cv::Scalar(NAN));
  try {
    triangulate(c, nan_map);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no valid pixel"), std::string::npos);
  }
  EXPECT_THROW(triangulate(c, cv::Mat::zeros(128, 128, CV_32F), cv::Mat::zeros(128, 128, CV_8U)), Error);
  EXPECT_THROW(triangulate(c, cv::Mat::zeros(128, 128, CV_8U)), Error);
}

TEST(Ply, BinaryLittleEndianRoundTripWithScalars) {
  cv::Mat xyz(2, 3, CV_32FC3), h(2, 3, CV_32F), valid(2, 3, CV_8U, cv::Scalar(255));
  for (int i = 0; i < 6; ++i) {
    xyz.at<cv::Vec3f>(i / 3, i % 3) = cv::Vec3f(float(i), float(10 + i), float(100 + i));
    h.at<float>(i / 3, i % 3) = 0.5f * i;
  }
  valid.at<uchar>(0, 1) = 0;
  xyz.at<cv::Vec3f>(1, 2)[2] = NAN;
  std::filesystem::create_directories(kScratch);
  const std::string path = (kScratch / "cloud.ply").string();
  EXPECT_EQ(write_ply(path, xyz, valid, {{"height_mm", h}}), 4u);
  const PlyCloud c = read_ply(path);
  ASSERT_EQ(c.properties, (std::vector<std::string>{"x", "y", "z", "height_mm"}));
  ASSERT_EQ(c.vertices.size(), 4u);
  EXPECT_EQ(c.vertices[1], (std::vector<float>{2, 12, 102, 1.0f}));
  EXPECT_THROW(write_ply(path, xyz, valid, {{"bad name", h}}), Error);
}
