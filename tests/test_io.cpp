// Image, HDF5 and configuration I/O.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include <opencv2/imgproc.hpp>
#include "data/h5_io.h"
#include "data/rig.h"
#include "fpp/image_io.h"
#include "scratch_dir.h"
#include "util/config.h"
#include "util/error.h"

using namespace hsure;
namespace fs = std::filesystem;

namespace {
const fs::path kScratch = hsure::test::scratch_dir("hsure_test_io");
std::string tmp(const std::string& name) {
  fs::create_directories(kScratch);
  return (kScratch / name).string();
}
}  // namespace

TEST(ImageIo, PngAndTiffRoundTrips) {
  cv::Mat f(5, 7, CV_32F);
  for (int i = 0; i < 35; ++i) f.at<float>(i) = 9.7f * i - 3.0f;
  fpp::write_png8(tmp("a.png"), f);
  const cv::Mat a = fpp::read_image(tmp("a.png"));
  ASSERT_EQ(a.type(), CV_8U);
  EXPECT_EQ(a.at<uchar>(0), 0);     // clamped
  EXPECT_EQ(a.at<uchar>(2), 16);    // 16.4 rounded
  EXPECT_EQ(a.at<uchar>(34), 255);  // clamped
  cv::Mat w(3, 3, CV_16U, cv::Scalar(60000));
  fpp::write_png16(tmp("b.png"), w);
  EXPECT_EQ(fpp::read_gray_float(tmp("b.png")).at<float>(1, 1), 60000.0f);
  f.at<float>(3) = NAN;
  fpp::write_tiff_f32(tmp("c.tiff"), f);
  cv::Mat c = fpp::read_gray_float(tmp("c.tiff"));
  EXPECT_TRUE(std::isnan(c.at<float>(3)));
  c.at<float>(3) = f.at<float>(3) = 0;
  EXPECT_EQ(cv::norm(c, f, cv::NORM_INF), 0.0);
}

TEST(ImageIo, ThreeChannelTiffIsLosslessAndInChannelOrderForOtherReaders) {
  cv::Mat xyz(4, 6, CV_32FC3);
  for (int i = 0; i < 24; ++i) xyz.at<cv::Vec3f>(i) = cv::Vec3f(0.001f * i, -12.5f + i, 400.25f + i);
  fpp::write_tiff_f32(tmp("xyz.tiff"), xyz);
  // tifffile, an independent reader: samples must be X, Y, Z exactly.
  EXPECT_EQ(std::system((HSURE_PYTHON " " HSURE_SOURCE_DIR "/tests/reference/xyz_tiff.py " + tmp("xyz.tiff")).c_str()),
            0);
}

TEST(ImageIo, MissingAndCorruptFilesGetClearErrors) {
  EXPECT_THROW(fpp::read_image(tmp("nope.png")), Error);
  std::ofstream(tmp("bad.png")) << "not a png";
  try {
    fpp::read_image(tmp("bad.png"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("corrupt"), std::string::npos);
  }
  fpp::write_png8(tmp("rgb.png"), cv::Mat(2, 2, CV_8UC3, cv::Scalar(1, 2, 3)));
  EXPECT_THROW(fpp::read_gray_float(tmp("rgb.png")), Error);
  // A DICOM file named .png (found by the fuzzer, tests/fuzz) never reaches
  // OpenCV, which would pick GDCM by the content and GDCM may abort.
  std::ofstream(tmp("dicom.png"), std::ios::binary) << std::string(128, '\0') << "DICM";
  try {
    fpp::read_image(tmp("dicom.png"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not a PNG, TIFF, PGM/PPM, BMP or JPEG file"), std::string::npos) << e.what();
  }
}

TEST(ImageIo, ColormapPngHasLegendAndHandlesNan) {
  cv::Mat v(50, 60, CV_32F);
  for (int i = 0; i < 3000; ++i) v.at<float>(i) = static_cast<float>(i);
  v.at<float>(7) = NAN;
  const auto range = fpp::write_colormap_png(tmp("map.png"), v, {0, 0, "mm", cv::COLORMAP_TURBO});
  EXPECT_DOUBLE_EQ(range.first, 0.0);
  EXPECT_DOUBLE_EQ(range.second, 2999.0);
  const cv::Mat img = fpp::read_image(tmp("map.png"));
  EXPECT_EQ(img.type(), CV_8UC3);
  EXPECT_GT(img.rows, 50);  // legend below
  EXPECT_GE(img.cols, 60);
  EXPECT_EQ(img.at<cv::Vec3b>(0, 7), cv::Vec3b(128, 128, 128));
}

TEST(H5Io, MapRoundTripAndErrors) {
  cv::Mat m(3, 4, CV_32F);
  for (int i = 0; i < 12; ++i) m.at<float>(i) = 0.25f * i;
  data::write_h5_map(tmp("m.h5"), "/pred/phase", m);
  EXPECT_EQ(cv::norm(data::read_h5_map(tmp("m.h5"), "/pred/phase"), m, cv::NORM_INF), 0.0);
  EXPECT_EQ(std::system((HSURE_PYTHON " " HSURE_SOURCE_DIR "/tests/reference/h5_value.py " + tmp("m.h5") +
                         " /pred/phase 3,4 2,3 2.75")
                            .c_str()),
            0);
  EXPECT_THROW(data::read_h5_map(tmp("m.h5"), "/nope"), Error);
  EXPECT_THROW(data::read_h5_map(tmp("nope.h5"), "/pred/phase"), Error);
  std::ofstream(tmp("fake.h5")) << "garbage";
  EXPECT_THROW(data::read_h5_map(tmp("fake.h5"), "/x"), Error);
  const auto p = data::parse_h5_path("runs/a.h5:/x/y");
  EXPECT_EQ(p.file, "runs/a.h5");
  EXPECT_EQ(p.dataset, "/x/y");
}

TEST(Config, UnknownKeysAreRejectedAndOverridesApply) {
  const std::string rig = HSURE_SOURCE_DIR "/configs/rigs/cpu-128.yaml";
  const auto r = data::RigConfig::Load(rig, {"fringes.carrier_periods_px=[5, 7, 11]", "camera.width=96"});
  EXPECT_EQ(r.fringes.carrier_periods_px, (std::vector<double>{5, 7, 11}));
  EXPECT_EQ(r.sampling.camera_width, 96);
  // The effective configuration reloads to the same values.
  std::ofstream(tmp("eff.yaml")) << r.ToYaml();
  const auto e = data::RigConfig::Load(tmp("eff.yaml"));
  EXPECT_EQ(e.fringes.carrier_periods_px, r.fringes.carrier_periods_px);
  EXPECT_EQ(e.sampling.camera_width, 96);
  // A heterodyne set (close periods, beats of 3 and 1 periods) round-trips too.
  const auto h = data::RigConfig::Load(rig, {"fringes.unwrapping=heterodyne", "fringes.fringe_counts=[32, 29, 27]"});
  EXPECT_EQ(h.fringes.unwrapping, fpp::Unwrapping::Heterodyne);
  std::ofstream(tmp("het.yaml")) << h.ToYaml();
  EXPECT_EQ(data::RigConfig::Load(tmp("het.yaml")).fringes.unwrapping, fpp::Unwrapping::Heterodyne);
  EXPECT_THROW(data::RigConfig::Load(rig, {"fringes.fringe_counts=[32, 29, 27]"}), Error);  // not hierarchical
  EXPECT_THROW(data::RigConfig::Load(rig, {"fringes.unwrapping=beats"}), Error);

  try {
    data::RigConfig::Load(rig, {"fringes.carier_periods=[1]"});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'fringes.carier_periods'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(data::RigConfig::Load(rig, {"camera.width=wide"}), Error);
  EXPECT_THROW(data::RigConfig::Load(rig, {"nokey"}), Error);
  EXPECT_THROW(data::RigConfig::Load(rig, {"fringes.fringe_counts=[32, 8, 2]"}), Error);
  EXPECT_THROW(data::RigConfig::Load(tmp("missing.yaml")), Error);
  // A list as a key (found by the fuzzer, tests/fuzz) is our error, not yaml-cpp's.
  {
    std::ifstream in(rig);
    std::ofstream(tmp("listkey.yaml")) << in.rdbuf() << "\n? [width, height]\n: 5\n";
  }
  try {
    data::RigConfig::Load(tmp("listkey.yaml"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("is a list or a mapping, not a name"), std::string::npos) << e.what();
  }
}
