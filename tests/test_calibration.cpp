#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>

#include "fpp/calibration.h"
#include "scratch_dir.h"
#include "synthetic_rig.h"
#include "util/error.h"

using namespace hsure;
using namespace hsure::fpp;

namespace {
const std::filesystem::path kScratch = hsure::test::scratch_dir("hsure_test_calibration");
std::string tmp_path(const std::string& name) {
  std::filesystem::create_directories(kScratch);
  return (kScratch / name).string();
}
void write_text(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

std::string error_of(const std::string& path, const CalibrationOverrides& o = {}) {
  try {
    load_calibration(path, o);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Calibration, SaveLoadRoundTripIsExactAndReadableByFileStorage) {
  Calibration c = test::make_rig();
  c.camera.dist = (cv::Mat_<double>(1, 5) << -0.1, 0.02, 0.001, -0.002, 0.0);
  c.reference_plane = {0, 0, 1, -5};
  const std::string path = tmp_path("rig.yaml");
  save_calibration(c, path);
  const Calibration r = load_calibration(path);
  EXPECT_LT(cv::norm(r.camera.K - c.camera.K), 1e-12);
  EXPECT_LT(cv::norm(r.projector.R - c.projector.R), 1e-12);
  EXPECT_LT(cv::norm(r.projector.t - c.projector.t), 1e-12);
  EXPECT_LT(cv::norm(r.camera.dist, c.camera.dist), 1e-15);
  EXPECT_EQ(r.projector.size, c.projector.size);
  EXPECT_EQ(r.fringe_count, 32);
  EXPECT_EQ(r.reference_plane, c.reference_plane);
  // Plain cv::FileStorage sees our keys.
  cv::FileStorage fs(path, cv::FileStorage::READ);
  cv::Mat K;
  fs["camera"]["K"] >> K;
  EXPECT_EQ(K.rows, 3);
  EXPECT_EQ(static_cast<std::string>(fs["phase_axis"]), "rows");
}

TEST(Calibration, ReadsOpenCvStereoKeysWithTheCameraAsWorld) {
  const Calibration rig = test::make_rig();
  // Projector pose relative to the camera: X_p = R X_c + T.
  const cv::Matx33d R = rig.projector.R * rig.camera.R.t();
  const cv::Vec3d T = rig.projector.t - R * rig.camera.t;
  const std::string path = tmp_path("stereo.yaml");
  {
    cv::FileStorage fs(path, cv::FileStorage::WRITE);
    fs << "M1" << cv::Mat(rig.camera.K) << "D1" << cv::Mat::zeros(1, 5, CV_64F) << "K2" << cv::Mat(rig.projector.K)
       << "D2" << cv::Mat::zeros(1, 5, CV_64F) << "R" << cv::Mat(R) << "T" << cv::Mat(T) << "E"
       << cv::Mat::eye(3, 3, CV_64F) << "size1" << std::vector<int>{128, 128} << "size2" << std::vector<int>{160, 200}
       << "phase_axis"
       << "rows";
  }
  EXPECT_NE(error_of(path).find("fringe_count"), std::string::npos);
  CalibrationOverrides o;
  o.fringe_count = 32;
  const Calibration c = load_calibration(path, o);
  EXPECT_LT(cv::norm(c.camera.R - cv::Matx33d::eye()), 1e-15);
  EXPECT_LT(cv::norm(c.projector.t - T), 1e-12);
  EXPECT_EQ(c.camera.size, cv::Size(128, 128));
  EXPECT_EQ(c.projector.size, cv::Size(160, 200));
  // Same world point, expressed in both frames, projects to the same projector pixel.
  const cv::Vec3d Xw(3, -2, 4);
  const cv::Point2d a = rig.projector.project(Xw), b = c.projector.project(rig.camera.R * Xw + rig.camera.t);
  EXPECT_NEAR(a.x, b.x, 1e-9);
  EXPECT_NEAR(a.y, b.y, 1e-9);
}

TEST(Calibration, MalformedFilesGetClearErrors) {
  const Calibration rig = test::make_rig();
  const std::string good = tmp_path("good.yaml");
  save_calibration(rig, good);
  std::ifstream in(good);
  const std::string text((std::istreambuf_iterator<char>(in)), {});

  EXPECT_NE(error_of(tmp_path("missing.yaml")).find("does not exist"), std::string::npos);

  const std::string garbage = tmp_path("garbage.yaml");
  write_text(garbage, "%YAML:1.0\n---\ncamera: [1, 2\n");
  EXPECT_NE(error_of(garbage).find("calibration"), std::string::npos);

  auto variant = [&](const std::string& from, const std::string& to) {
    std::string t = text;
    const auto pos = t.find(from);
    EXPECT_NE(pos, std::string::npos) << from;
    t.replace(pos, from.size(), to);
    const std::string p = tmp_path("variant.yaml");
    write_text(p, t);
    return error_of(p);
  };
  EXPECT_NE(variant("fringe_count:", "fringe_cuont:").find("unknown key 'fringe_cuont'"), std::string::npos);
  EXPECT_NE(variant("phase_axis: rows", "phase_axis: diagonal").find("rows, cols"), std::string::npos);
  const std::string negative = variant("width: 128", "width: -128");
  EXPECT_NE(negative.find("'camera.width' must be a whole number of pixels from 1 to 16384"), std::string::npos)
      << negative;
  // Beyond int: refused before the cast (found by the fuzzer, tests/fuzz).
  const std::string huge = variant("width: 128", "width: 1.0e+300");
  EXPECT_NE(huge.find("'camera.width' must be a whole number of pixels"), std::string::npos) << huge;
  const std::string zero_count = variant("fringe_count: 32", "fringe_count: 0");
  EXPECT_NE(zero_count.find("fringe_count must be positive"), std::string::npos) << zero_count;
}

TEST(Calibration, AMatrixSizeThatIsNotASmallIntegerIsRefusedBeforeOpenCvReadsIt) {
  // Found by the fuzzer (tests/fuzz): "rows:" followed by a stray byte made
  // OpenCV's parser allocate tens of GB.
  const std::string good = calibration_to_yaml(test::make_rig());
  ASSERT_NE(good.find("rows: 3"), std::string::npos);
  EXPECT_NO_THROW(calibration_from_yaml(good, "good"));
  for (const std::string bad : {"rows:\xb0"
                                "3",
                                "rows: 300", "rows: -1", "rows: 3e9", "rows: "}) {
    std::string text = good;
    text.replace(text.find("rows: 3"), 7, bad);
    try {
      calibration_from_yaml(text, "bad");
      ADD_FAILURE() << "accepted " << bad;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("1 to 16 rows and columns"), std::string::npos) << e.what();
    }
  }
}

TEST(Calibration, RejectsNonRotationAndBadMatrixShapes) {
  Calibration c = test::make_rig();
  c.projector.R(0, 0) += 0.1;
  EXPECT_THROW(c.Check(), Error);
  const std::string path = tmp_path("shape.yaml");
  {
    cv::FileStorage fs(path, cv::FileStorage::WRITE);
    fs << "K1" << cv::Mat::eye(2, 2, CV_64F) << "K2" << cv::Mat::eye(3, 3, CV_64F) << "R" << cv::Mat::eye(3, 3, CV_64F)
       << "T" << cv::Mat::zeros(3, 1, CV_64F) << "size1" << std::vector<int>{8, 8} << "size2" << std::vector<int>{8, 8}
       << "fringe_count" << 8;
  }
  EXPECT_NE(error_of(path).find("'K1' must be 3x3, got 2x2"), std::string::npos) << error_of(path);
}

TEST(Calibration, TheReferenceFrameKeepsEveryPixelAndHeight) {
  // A measured calibration: the camera is the world, the reference plane tilted.
  Calibration c = test::make_rig();
  const cv::Vec3d n = cv::normalize(cv::Vec3d(0.1, -0.2, 1.0));
  c.reference_plane = {n[0], n[1], n[2], 7.5};
  const Calibration r = in_reference_frame(c);
  EXPECT_EQ(r.reference_plane, cv::Vec4d(0, 0, 1, 0));
  // The new frame's origin is where the camera's optical axis meets the
  // plane (its image is the principal point), and the camera stands at its height.
  const cv::Point2d o = r.camera.project({0, 0, 0});
  EXPECT_NEAR(o.x, r.camera.K(0, 2), 1e-9);
  EXPECT_NEAR(o.y, r.camera.K(1, 2), 1e-9);
  EXPECT_NEAR(r.camera.centre()[2], c.height(c.camera.centre()), 1e-9);
  // Points keep their pixels in both devices and their heights: map a point
  // of the old world to the new one through the camera frame.
  for (const cv::Vec3d& X : {cv::Vec3d(1, 2, 3), cv::Vec3d(-4, 0.5, -2), cv::Vec3d(0.3, -3, 1)}) {
    const cv::Vec3d X_cam = c.camera.R * X + c.camera.t;
    const cv::Vec3d Y = r.camera.R.t() * (X_cam - r.camera.t);
    EXPECT_LT(cv::norm(r.camera.project(Y) - c.camera.project(X)), 1e-9);
    EXPECT_LT(cv::norm(r.projector.project(Y) - c.projector.project(X)), 1e-9);
    EXPECT_NEAR(r.height(Y), c.height(X), 1e-9);
  }
}
