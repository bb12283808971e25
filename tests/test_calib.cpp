// hsure-calib against the virtual rig's exact geometry: boards rendered at
// random poses by `hsure-data board`, calibrated, and compared with the
// rig's K, R, T and the reference pose's board plane.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calib/calibrate.h"
#include "data/board.h"
#include "data/dataset.h"
#include "data/labels.h"
#include "data/rig.h"
#include "doc_keys.h"
#include "fpp/image_io.h"
#include "fpp/triangulation.h"
#include "run_command.h"
#include "scratch_dir.h"
#include "util/error.h"

using namespace hsure;
namespace fs = std::filesystem;
using hsure::test::run_command;

namespace {

const fs::path kDir = hsure::test::scratch_dir("hsure_calib");
const std::string kRig = HSURE_SOURCE_DIR "/configs/rigs/calib-256.yaml";
const std::string kBoard = HSURE_SOURCE_DIR "/configs/boards/calib-256.yaml";

double rotation_deg(const cv::Matx33d& a, const cv::Matx33d& b) {
  cv::Vec3d r;
  cv::Rodrigues(a * b.t(), r);
  return cv::norm(r) * 180.0 / M_PI;
}

struct SphereFit {
  double radius_mm = 0, rms_mm = 0;
};

// Least-squares sphere through the points: the algebraic fit |p|^2 = 2 c.p +
// (r^2 - |c|^2), linear in (c, r^2 - |c|^2), then Gauss-Newton on the
// geometric residuals |p - c| - r, whose RMS is reported.
SphereFit fit_sphere(const std::vector<cv::Vec3d>& p) {
  cv::Mat A(static_cast<int>(p.size()), 4, CV_64F), b(static_cast<int>(p.size()), 1, CV_64F);
  for (int i = 0; i < A.rows; ++i) {
    A.at<double>(i, 0) = 2 * p[i][0];
    A.at<double>(i, 1) = 2 * p[i][1];
    A.at<double>(i, 2) = 2 * p[i][2];
    A.at<double>(i, 3) = 1;
    b.at<double>(i) = p[i].dot(p[i]);
  }
  cv::Mat x;
  cv::solve(A, b, x, cv::DECOMP_SVD);
  cv::Vec3d c(x.at<double>(0), x.at<double>(1), x.at<double>(2));
  double r = std::sqrt(x.at<double>(3) + c.dot(c));
  for (int it = 0; it < 10; ++it) {
    cv::Mat J(A.rows, 4, CV_64F), e(A.rows, 1, CV_64F);
    for (int i = 0; i < A.rows; ++i) {
      const cv::Vec3d d = p[i] - c;
      const double n = cv::norm(d);
      for (int k = 0; k < 3; ++k) J.at<double>(i, k) = -d[k] / n;
      J.at<double>(i, 3) = -1;
      e.at<double>(i) = n - r;
    }
    cv::Mat step;
    cv::solve(J, -e, step, cv::DECOMP_SVD);
    c += cv::Vec3d(step.at<double>(0), step.at<double>(1), step.at<double>(2));
    r += step.at<double>(3);
  }
  double sq = 0;
  for (const auto& q : p) sq += std::pow(cv::norm(q - c) - r, 2);
  return {r, std::sqrt(sq / static_cast<double>(p.size()))};
}

// The sphere's points in `frames_dir` (hsure-data simulate --dump-frames,
// scene 0), labelled as hsure-data import labels captures (INTER_AREA to the
// camera's size, phase shifting, temporal unwrapping), triangulated with
// `calib` over `mask`.
std::vector<cv::Vec3d> sphere_points(const std::string& frames_dir, const data::RigConfig& rig,
                                     const fpp::Calibration& calib, const cv::Mat& mask) {
  const std::size_t nf = rig.fringes.num_frequencies();
  std::vector<std::vector<cv::Mat>> frames(nf);
  for (std::size_t i = 0; i < nf; ++i)
    for (int m = 0; m < rig.fringes.psp_steps[i]; ++m) {
      char name[32];
      std::snprintf(name, sizeof(name), "/scene_00000/%s_%02d.png", fpp::FringeSet::frequency_name(i, nf).c_str(), m);
      frames[i].push_back(fpp::read_gray_float(frames_dir + name));
    }
  const cv::Mat hfcf = fpp::read_gray_float(frames_dir + "/scene_00000/hfcf.png");
  data::Preprocess pre;
  pre.output = calib.camera.size;
  data::LabelOptions lo;
  lo.min_height_mm = -1e3;
  lo.max_height_mm = 1e3;
  const data::SceneLabels labels = data::make_labels(hfcf, frames, pre, rig.fringes, calib, lo);
  const fpp::TriangulationResult tri = fpp::triangulate(calib, labels.phase_psp[0], mask & labels.mask);
  std::vector<cv::Vec3d> points;
  for (int y = 0; y < mask.rows; ++y)
    for (int x = 0; x < mask.cols; ++x)
      if (tri.valid.at<uchar>(y, x)) points.push_back(tri.xyz.at<cv::Vec3f>(y, x));
  return points;
}

// The contrast of the finest column fringes of pose_00 (B / A, B the
// modulation of the N phase steps, (2 / N) |sum_n I_n exp(-2 pi i n / N)|,
// A the white frame), averaged over the board's bright squares.
double finest_fringe_contrast(const std::string& captures, const data::RigConfig& rig) {
  const int n = rig.fringes.psp_steps[0];
  const cv::Mat white = fpp::read_gray_float(captures + "/pose_00/white.png");
  double brightest = 0;
  cv::minMaxLoc(white, nullptr, &brightest);
  const cv::Mat bright = white > 0.5 * brightest;
  cv::Mat re = cv::Mat::zeros(white.size(), CV_32F), im = re.clone();
  for (int m = 0; m < n; ++m) {
    const cv::Mat f =
        fpp::read_gray_float(captures + "/pose_00/" +
                             data::calibration_frame_name(fpp::PhaseAxis::Cols, 0, rig.fringes.num_frequencies(), m));
    re += f * std::cos(2 * M_PI * m / n);
    im -= f * std::sin(2 * M_PI * m / n);
  }
  cv::Mat modulation;
  cv::magnitude(re, im, modulation);
  return cv::mean(modulation, bright)[0] * 2.0 / n / cv::mean(white, bright)[0];
}

}  // namespace

TEST(Board, FeaturesAndAlbedoFollowOpenCVsLayout) {
  data::BoardConfig b;  // 7 x 5 chessboard
  const auto p = b.object_points();
  ASSERT_EQ(p.size(), 35u);
  EXPECT_FLOAT_EQ(p[1].x, static_cast<float>(b.spacing_mm));  // row by row, x along a row
  EXPECT_FLOAT_EQ(p[7].y, static_cast<float>(b.spacing_mm));
  // Squares around an inner corner alternate; the border is light.
  const double h = 0.5 * b.spacing_mm;
  EXPECT_NE(b.albedo(h, h), b.albedo(-h, h));
  EXPECT_EQ(b.albedo(h, h), b.albedo(-h, -h));
  EXPECT_EQ(b.albedo(b.extent().x + 0.1, 0), b.light_albedo);
  b.pattern = data::BoardPattern::AsymmetricCircles;
  const auto q = b.object_points();
  EXPECT_FLOAT_EQ(q[1].x, static_cast<float>(2 * b.spacing_mm));  // OpenCV's asymmetric grid
  EXPECT_FLOAT_EQ(q[7].x, static_cast<float>(b.spacing_mm));      // the second row shifted by one spacing
  EXPECT_EQ(b.albedo(q[8].x, q[8].y), b.dark_albedo);
  EXPECT_EQ(b.albedo(q[8].x + 0.5 * b.spacing_mm, q[8].y), b.light_albedo);
  b.circle_diameter_mm = 2 * b.spacing_mm;
  EXPECT_THROW(b.Check(), Error);
}

TEST(Board, TheDocsTableListsExactlyTheKeysABoardFileHoldsAndEachReadsBack) {
  const data::BoardConfig b = data::BoardConfig::Load(HSURE_SOURCE_DIR "/configs/boards/charuco-256.yaml");
  EXPECT_EQ(test::yaml_keys(b.ToYaml()),
            test::documented_keys(HSURE_SOURCE_DIR "/docs/calibration.md", {"`hsure-calib`"}));
  // Every value back to its last digit (a board file written by hsure-data
  // board is what hsure-calib reads), and every key read: one not read would
  // be refused as unknown.
  data::BoardConfig odd = b;
  odd.spacing_mm = 1.0 / 3;
  odd.marker_ratio = 0.7123456789012345;
  odd.dark_albedo = 0.1 + 1e-12;
  fs::create_directories(kDir);
  std::ofstream(kDir / "board.yaml") << odd.ToYaml();
  const data::BoardConfig back = data::BoardConfig::Load((kDir / "board.yaml").string());
  EXPECT_EQ(back.spacing_mm, odd.spacing_mm);
  EXPECT_EQ(back.marker_ratio, odd.marker_ratio);
  EXPECT_EQ(back.dark_albedo, odd.dark_albedo);
  EXPECT_EQ(back.ToYaml(), odd.ToYaml());
  fs::remove(kDir / "board.yaml");
}

TEST(Board, CharucoPrintIsOpenCVsBoard) {
  // The board of configs/boards/charuco-256.yaml (an odd number of square
  // rows) and one with an even number, where OpenCV's y-down rows and ours
  // differ in parity.
  data::BoardConfig odd = data::BoardConfig::Load(HSURE_SOURCE_DIR "/configs/boards/charuco-256.yaml"), even = odd;
  ASSERT_EQ(odd.pattern, data::BoardPattern::Charuco);
  even.cols = 4;
  even.rows = 5;
  for (const data::BoardConfig& b : {odd, even}) {
    const double s = b.spacing_mm, side = b.marker_ratio * s, inset = 0.5 * (s - side), top = (b.rows + 1) * s;
    const auto dict = data::aruco_dictionary(b.dictionary);
    const auto board =
        cv::aruco::CharucoBoard::create(b.cols + 1, b.rows + 1, static_cast<float>(s), static_cast<float>(side), dict);
    // Marker ids by square, and the corners. OpenCV's frame: origin at the
    // board's top-left corner, y down; ours: origin at the first inner
    // corner from the bottom, y up.
    for (std::size_t k = 0; k < board->ids.size(); ++k) {
      const cv::Point3f top_left = board->objPoints[k][0];
      EXPECT_EQ(b.charuco_marker_id(static_cast<int>(std::lround((top_left.x - inset) / s)),
                                    static_cast<int>(std::lround((top - top_left.y - side - inset) / s))),
                board->ids[k]);
    }
    const auto object = b.object_points();
    ASSERT_EQ(object.size(), board->chessboardCorners.size());
    for (std::size_t k = 0; k < object.size(); ++k) {
      const cv::Point3f c = board->chessboardCorners[k];
      EXPECT_LT(cv::norm(object[k] - cv::Point3f(c.x - static_cast<float>(s), static_cast<float>(top - s) - c.y, 0)),
                1e-4);
    }
    // Printed at 10 px/mm (image rows downwards from the largest y): OpenCV
    // finds every marker and every corner where the print has it.
    const cv::Rect2d e = b.extent();
    const double ppm = 10;
    cv::Mat print(static_cast<int>(e.height * ppm), static_cast<int>(e.width * ppm), CV_8U);
    for (int r = 0; r < print.rows; ++r)
      for (int c = 0; c < print.cols; ++c)
        print.at<uchar>(r, c) =
            cv::saturate_cast<uchar>(255 * b.albedo(e.x + (c + 0.5) / ppm, e.y + e.height - (r + 0.5) / ppm));
    std::vector<std::vector<cv::Point2f>> markers;
    std::vector<int> ids, corner_ids;
    cv::aruco::detectMarkers(print, dict, markers, ids);
    EXPECT_EQ(ids.size(), board->ids.size());
    std::vector<cv::Point2f> corners;
    cv::aruco::interpolateCornersCharuco(markers, ids, print, board, corners, corner_ids);
    ASSERT_EQ(corner_ids.size(), object.size());
    for (std::size_t i = 0; i < corners.size(); ++i) {
      const cv::Point3f& o = object.at(static_cast<std::size_t>(corner_ids[i]));
      const cv::Point2f expected(static_cast<float>((o.x - e.x) * ppm - 0.5),
                                 static_cast<float>((e.y + e.height - o.y) * ppm - 0.5));
      // Within a pixel: OpenCV's refinement of this binary print (its edges
      // on pixel boundaries) lands about half a pixel off, while a corner
      // given another's id would be a square (90 px) off.
      EXPECT_LT(cv::norm(corners[i] - expected), 1.0) << corner_ids[i];
    }
  }
}

TEST(Calib, ProjectorPointsAreExactOnASmoothMapAndMissingWithoutPhase) {
  // An affine camera -> projector map, with a hole: the plane fit is exact.
  calib::ProjectorMaps m{cv::Mat(40, 50, CV_32F), cv::Mat(40, 50, CV_32F)};
  for (int v = 0; v < 40; ++v)
    for (int u = 0; u < 50; ++u) {
      m.x.at<float>(v, u) = static_cast<float>(10 + 1.3 * u + 0.2 * v);
      m.y.at<float>(v, u) = static_cast<float>(-4 + 0.1 * u + 1.7 * v);
    }
  m.x(cv::Rect(20, 20, 3, 3)).setTo(std::nanf(""));
  calib::CalibOptions o;
  const auto p = calib::projector_points(m, {{21.3f, 20.6f}, {5.5f, 30.25f}, {0.f, 0.f}}, o);
  EXPECT_NEAR(p[0].x, 10 + 1.3 * 21.3 + 0.2 * 20.6, 1e-3);
  EXPECT_NEAR(p[0].y, -4 + 0.1 * 21.3 + 1.7 * 20.6, 1e-3);
  EXPECT_NEAR(p[1].x, 10 + 1.3 * 5.5 + 0.2 * 30.25, 1e-3);
  EXPECT_TRUE(std::isfinite(p[2].x));  // a corner: a quarter window, still 12+ pixels
  m.x.setTo(std::nanf(""));
  EXPECT_FALSE(std::isfinite(calib::projector_points(m, {{21.3f, 20.6f}}, o)[0].x));
}

TEST(Calib, RecoversTheVirtualRigFromBoardCaptures) {
  fs::remove_all(kDir);
  fs::create_directories(kDir);
  const std::string caps = (kDir / "captures").string(), out = (kDir / "calib.yaml").string();
  auto r = run_command(std::string(HSURE_DATA_EXE) + " board --rig " + kRig + " --board " + kBoard +
                       " --poses 9 --seed 3 --max-tilt-deg 40 --out " + caps);
  ASSERT_EQ(r.code, 0) << r.output;
  // A pose the board is not in: listed and skipped.
  fs::create_directories(kDir / "captures" / "pose_99");
  fs::copy_file(kDir / "captures" / "pose_00" / "white.png", kDir / "captures" / "pose_99" / "white.png");
  {
    cv::Mat blank(256, 256, CV_8U, cv::Scalar(8));
    ASSERT_TRUE(cv::imwrite((kDir / "captures" / "pose_99" / "white.png").string(), blank));
  }
  const std::string calib_cmd = std::string(HSURE_CALIB_EXE) + " --captures " + caps + " --board " + kBoard +
                                " --rig " + kRig + " --distortion k1k2 --out " + out;
  r = run_command(calib_cmd);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("pose_99 skipped"), std::string::npos) << r.output;

  const fpp::Calibration got = fpp::load_calibration(out);
  const fpp::Calibration truth = fpp::load_calibration(caps + "/truth.yaml");
  // Intrinsics: focal lengths within 0.5%, principal points within 1 px.
  for (const auto& [g, t] : {std::pair{got.camera, truth.camera}, std::pair{got.projector, truth.projector}}) {
    EXPECT_NEAR(g.K(0, 0), t.K(0, 0), 0.005 * t.K(0, 0));
    EXPECT_NEAR(g.K(1, 1), t.K(1, 1), 0.005 * t.K(1, 1));
    EXPECT_NEAR(g.K(0, 2), t.K(0, 2), 1.0);
    EXPECT_NEAR(g.K(1, 2), t.K(1, 2), 1.0);
    EXPECT_EQ(g.size, t.size);
    // No distortion in the virtual rig: the k1 k2 found displace a point by
    // under 0.2 px half way to the field's corner, where the boards were (the
    // outer field is extrapolation: the boards fill its central part).
    const double r2 = std::pow(t.size.width / (4 * t.K(0, 0)), 2) * 2;
    EXPECT_LT(std::abs(g.dist.at<double>(0) * r2 + g.dist.at<double>(1) * r2 * r2) * std::sqrt(r2) * t.K(0, 0), 0.2);
  }
  // Extrinsics: the projector relative to the camera.
  const cv::Matx33d R_truth = truth.projector.R * truth.camera.R.t();
  const cv::Vec3d T_truth = truth.projector.t - R_truth * truth.camera.t;
  EXPECT_LT(rotation_deg(got.projector.R, R_truth), 0.1);
  EXPECT_LT(cv::norm(got.projector.t - T_truth), 0.005 * cv::norm(T_truth)) << got.projector.t << " vs " << T_truth;
  EXPECT_EQ(got.axis, truth.axis);
  EXPECT_EQ(got.fringe_count, truth.fringe_count);
  // The reference plane is pose_00's board plane, in the camera frame.
  const auto poses = nlohmann::json::parse(std::ifstream(caps + "/poses.json"));
  cv::Matx33d Rb;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) Rb(i, j) = poses[0]["R"][i][j];
  const cv::Vec3d tb(poses[0]["t"][0], poses[0]["t"][1], poses[0]["t"][2]);
  const cv::Vec3d n_cam = truth.camera.R * (Rb * cv::Vec3d(0, 0, 1)), p_cam = truth.camera.R * tb + truth.camera.t;
  const cv::Vec3d n(got.reference_plane[0], got.reference_plane[1], got.reference_plane[2]);
  EXPECT_LT(std::acos(std::min(1.0, std::abs(n.dot(n_cam)))) * 180 / M_PI, 0.1);
  // pose_00's origin lies on it, within the depth error a 0.3% focal error makes.
  EXPECT_NEAR(n.dot(p_cam) + got.reference_plane[3], 0.0, 0.003 * cv::norm(p_cam));
  EXPECT_GT(got.reference_plane[3], 0);  // the camera is above the plane

  // The report, the OpenCV stereo file (read back the same) and the residual images.
  const auto rep = nlohmann::json::parse(std::ifstream(kDir / "calib.report.json"));
  EXPECT_EQ(rep["poses_used"], 9);
  EXPECT_LT(rep["joint_rms_px"].get<double>(), 0.2);
  EXPECT_EQ(rep["poses"].back()["used"], false);
  EXPECT_NE(rep["poses"].back()["skipped_because"].get<std::string>().find("not found"), std::string::npos);
  EXPECT_EQ(rep["poses"][0]["camera_errors_px"].size(), 35u);
  const fpp::Calibration cv_file = fpp::load_calibration((kDir / "calib.opencv.yaml").string());
  EXPECT_LT(rotation_deg(cv_file.projector.R, got.projector.R), 1e-9);
  EXPECT_LT(cv::norm(cv_file.projector.t - got.projector.t), 1e-9);
  EXPECT_TRUE(fs::exists(kDir / "calib.residuals" / "pose_00.png"));

  // Too few usable poses: an error that says what to recapture.
  r = run_command(calib_cmd + " --min-poses 10");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("only 9 of 10 poses are usable"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("pose_99: the chessboard"), std::string::npos) << r.output;
  // All poses alike (the same pose four times): refused, with what to do.
  const fs::path same = kDir / "same";
  fs::create_directories(same);
  for (int k = 0; k < 4; ++k)
    fs::copy(kDir / "captures" / "pose_01", same / ("pose_" + std::to_string(k)), fs::copy_options::recursive);
  r = run_command(std::string(HSURE_CALIB_EXE) + " --captures " + same.string() + " --board " + kBoard + " --rig " +
                  kRig + " --out " + (kDir / "same.yaml").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("recapture with the board tilted"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(kDir / "same.yaml"));
  // A missing frame skips its pose by name.
  fs::remove(same / "pose_2" / "cols" / "mid_03.png");
  r = run_command(std::string(HSURE_CALIB_EXE) + " --captures " + same.string() + " --board " + kBoard + " --rig " +
                  kRig + " --out " + (kDir / "same.yaml").string());
  EXPECT_NE(r.output.find("missing cols/mid_03.png"), std::string::npos) << r.output;
  fs::remove_all(kDir);
}

TEST(Calib, NoiseFreeCapturesGiveTheRigToAFractionOfAPixel) {
  // No read noise, a full well so deep that shot noise vanishes: only the
  // 8-bit quantisation and the defocus remain, and 4 x 4 sensor samples per
  // pixel (the article's) integrate the board's edges more finely than 2 x 2.
  const fs::path dir = kDir / "noise_free";
  fs::remove_all(dir);
  const std::string caps = (dir / "captures").string(), out = (dir / "calib.yaml").string();
  const std::string quiet_rig =
      " --set radiometry.read_noise_dn=0 --set radiometry.full_well_e=1e9 --set radiometry.supersample=4";
  auto r = run_command(std::string(HSURE_DATA_EXE) + " board --rig " + kRig + quiet_rig + " --board " + kBoard +
                       " --poses 12 --seed 5 --max-tilt-deg 40 --out " + caps);
  ASSERT_EQ(r.code, 0) << r.output;
  r = run_command(std::string(HSURE_CALIB_EXE) + " --captures " + caps + " --board " + kBoard + " --rig " + kRig +
                  " --distortion none --out " + out);
  ASSERT_EQ(r.code, 0) << r.output;
  const fpp::Calibration got = fpp::load_calibration(out), truth = fpp::load_calibration(caps + "/truth.yaml");
  for (const auto& [g, t] : {std::pair{got.camera, truth.camera}, std::pair{got.projector, truth.projector}}) {
    // 0.09% (camera) and 0.08% (projector) on these poses, limited by the
    // poses' spread: with tilts up to 30 instead of 40 degrees both were
    // 0.13-0.15%.
    EXPECT_NEAR(g.K(0, 0), t.K(0, 0), 0.001 * t.K(0, 0));
    EXPECT_NEAR(g.K(1, 1), t.K(1, 1), 0.001 * t.K(1, 1));
    EXPECT_NEAR(g.K(0, 2), t.K(0, 2), 0.5);
    EXPECT_NEAR(g.K(1, 2), t.K(1, 2), 0.5);
  }
  const cv::Matx33d R_truth = truth.projector.R * truth.camera.R.t();
  const cv::Vec3d T_truth = truth.projector.t - R_truth * truth.camera.t;
  EXPECT_LT(rotation_deg(got.projector.R, R_truth), 0.05);
  EXPECT_NEAR(cv::norm(got.projector.t), cv::norm(T_truth), 0.001 * cv::norm(T_truth));  // the baseline
  const auto rep = nlohmann::json::parse(std::ifstream(dir / "calib.report.json"));
  EXPECT_LT(rep["joint_rms_px"].get<double>(), 0.05);
  std::printf(
      "noise-free, 12 poses: camera fx %.3f (truth %.3f), projector fx %.3f (%.3f), baseline %.4f mm (%.4f), "
      "rotation error %.4f deg, joint RMS %.4f px\n",
      got.camera.K(0, 0), truth.camera.K(0, 0), got.projector.K(0, 0), truth.projector.K(0, 0),
      cv::norm(got.projector.t), cv::norm(T_truth), rotation_deg(got.projector.R, R_truth),
      rep["joint_rms_px"].get<double>());

  // A sphere of known radius on the same rig, measured by phase shifting and
  // temporal unwrapping through the recovered calibration and through the
  // exact one: the radius, and the fit RMS against the exact calibration's.
  {
    std::ofstream(dir / "sphere.yaml") << "count: 1\nseed: 4\nobjects_per_scene: [1, 1]\n"
                                          "shape_weights: {freeform: 0, sphere: 1, cylinder: 0, box_steps: 0}\n";
    const std::string frames = (dir / "sphere").string();
    r = run_command(std::string(HSURE_DATA_EXE) + " simulate --quiet --rig " + kRig + quiet_rig + " --scenes " +
                    (dir / "sphere.yaml").string() + " --out " + (dir / "sphere.h5").string() + " --dump-frames " +
                    frames);
    ASSERT_EQ(r.code, 0) << r.output;
    const data::DatasetReader ds((dir / "sphere.h5").string());
    double radius = 0;
    const nlohmann::json scene = nlohmann::json::parse(ds.scene_json(0));
    for (const auto& o : scene["objects"])
      if (o["shape"] == "sphere") radius = o["size"][0];
    ASSERT_GT(radius, 0);
    // The sphere's pixels, less a 3-pixel rim (mixed pixels at its outline)
    // and its shadow.
    cv::Mat mask = (ds.map_u8("/truth/object_id", 0) == 1) & (ds.map_u8("/truth/shadow", 0) == 0);
    cv::erode(mask, mask, cv::getStructuringElement(cv::MORPH_ELLIPSE, {7, 7}));
    ASSERT_GT(cv::countNonZero(mask), 1000);
    const data::RigConfig rig = data::RigConfig::Load(kRig, {});
    const SphereFit exact = fit_sphere(sphere_points(frames, rig, truth, mask)),
                    measured = fit_sphere(sphere_points(frames, rig, got, mask));
    std::printf(
        "sphere of radius %.4f mm: %.4f mm (RMS %.4f mm) through the recovered calibration, %.4f mm (RMS %.4f "
        "mm) through the exact one\n",
        radius, measured.radius_mm, measured.rms_mm, exact.radius_mm, exact.rms_mm);
    EXPECT_NEAR(exact.radius_mm, radius, 0.002 * radius);
    EXPECT_NEAR(measured.radius_mm, radius, 0.002 * radius);
    EXPECT_LT(measured.rms_mm, 1.2 * exact.rms_mm);
  }
  fs::remove_all(dir);
}

TEST(Calib, AStronglyDefocusedProjectorCalibratesLikeAFocusedOne) {
  // The projector as an inverse camera needs no sharp projector image of the
  // board (Li, Karpinsky and Zhang 2014): each feature is mapped to the
  // projector through the absolute phase, and a symmetric blur of a sinusoid
  // lowers its modulation but keeps its phase. Same poses and noise, the
  // projector's defocus at the rig's 0.5 px and at 2.5 px (Gaussian sigma):
  // the modulation of the finest calibration fringes (32 over 320 px, period
  // 10 px) falls from exp(-2 pi^2 sigma^2 / p^2) = 0.95 to 0.29.
  const fs::path dir = kDir / "defocus";
  fs::remove_all(dir);
  for (const double sigma : {0.5, 2.5}) {
    const std::string tag = sigma < 1 ? "focused" : "defocused";
    const std::string caps = (dir / tag).string(), out = (dir / (tag + ".yaml")).string();
    auto r = run_command(std::string(HSURE_DATA_EXE) + " board --rig " + kRig +
                         " --set radiometry.projector_defocus_px=" + std::to_string(sigma) + " --board " + kBoard +
                         " --poses 9 --seed 3 --max-tilt-deg 40 --out " + caps);
    ASSERT_EQ(r.code, 0) << r.output;
    r = run_command(std::string(HSURE_CALIB_EXE) + " --captures " + caps + " --board " + kBoard + " --rig " + kRig +
                    " --distortion k1 --out " + out);
    ASSERT_EQ(r.code, 0) << r.output;
    const fpp::Calibration got = fpp::load_calibration(out);
    const fpp::Calibration truth = fpp::load_calibration(caps + "/truth.yaml");
    for (const auto& [g, t] : {std::pair{got.camera, truth.camera}, std::pair{got.projector, truth.projector}}) {
      EXPECT_NEAR(g.K(0, 0), t.K(0, 0), 0.005 * t.K(0, 0)) << tag;
      EXPECT_NEAR(g.K(1, 1), t.K(1, 1), 0.005 * t.K(1, 1)) << tag;
      EXPECT_NEAR(g.K(0, 2), t.K(0, 2), 1.0) << tag;
      EXPECT_NEAR(g.K(1, 2), t.K(1, 2), 1.0) << tag;
    }
    const cv::Matx33d R_truth = truth.projector.R * truth.camera.R.t();
    const cv::Vec3d T_truth = truth.projector.t - R_truth * truth.camera.t;
    EXPECT_LT(rotation_deg(got.projector.R, R_truth), 0.1) << tag;
    EXPECT_LT(cv::norm(got.projector.t - T_truth), 0.005 * cv::norm(T_truth)) << tag;
    const auto rep = nlohmann::json::parse(std::ifstream(dir / (tag + ".report.json")));
    const double rms = rep["joint_rms_px"].get<double>();
    EXPECT_LT(rms, 0.3) << tag;
    std::printf(
        "projector defocus %.1f px: camera fx %+.3f%%, projector fx %+.3f%% fy %+.3f%%, baseline %+.3f%%, rotation "
        "error %.4f deg, joint RMS %.4f px\n",
        sigma, 100 * (got.camera.K(0, 0) / truth.camera.K(0, 0) - 1),
        100 * (got.projector.K(0, 0) / truth.projector.K(0, 0) - 1),
        100 * (got.projector.K(1, 1) / truth.projector.K(1, 1) - 1),
        100 * (cv::norm(got.projector.t) / cv::norm(T_truth) - 1), rotation_deg(got.projector.R, R_truth), rms);
  }
  // The captures were that blurred: the contrast ratio of the finest
  // fringes is the blur's, 0.29 / 0.95 (the camera's blur, the same in both,
  // cancels).
  const data::RigConfig rig = data::RigConfig::Load(kRig, {});
  const double ratio = finest_fringe_contrast((dir / "defocused").string(), rig) /
                       finest_fringe_contrast((dir / "focused").string(), rig);
  std::printf("finest fringes' contrast, defocused / focused: %.3f (a Gaussian blur of 2.5 against 0.5 px: %.3f)\n",
              ratio, std::exp(-2 * M_PI * M_PI * (2.5 * 2.5 - 0.5 * 0.5) / 100));
  EXPECT_NEAR(ratio, std::exp(-2 * M_PI * M_PI * (2.5 * 2.5 - 0.5 * 0.5) / 100), 0.05);
  fs::remove_all(dir);
}

TEST(Calib, RecoversTheLensDistortionTheBoardWasCapturedThrough) {
  // The virtual rig with radially distorting lenses (2 px at the corners of
  // the camera's image, -2 px at the projector's), captured noise-free through
  // them (hsure-data board --calib): hsure-calib with k1 k2 gives back the
  // pixel of every normalised image point across both images to a fraction
  // of a pixel, where a calibration without distortion misses it by about
  // the distortion itself.
  const fs::path dir = kDir / "distorted";
  fs::remove_all(dir);
  fs::create_directories(dir);
  fpp::Calibration lens = data::RigConfig::Load(kRig).calibration();
  auto distort = [](fpp::DeviceModel& d, double corner_px) {
    const double x = 0.5 * d.size.width / d.K(0, 0), y = 0.5 * d.size.height / d.K(1, 1), r2 = x * x + y * y;
    d.dist = (cv::Mat_<double>(1, 5) << corner_px / (d.K(0, 0) * r2 * std::sqrt(r2)), 0, 0, 0, 0);
  };
  distort(lens.camera, 2.0);
  distort(lens.projector, -2.0);
  std::ofstream(dir / "lens.yaml") << fpp::calibration_to_yaml(lens);
  const std::string caps = (dir / "captures").string();
  const std::string quiet_rig = " --set radiometry.read_noise_dn=0 --set radiometry.full_well_e=1e9";
  auto r =
      run_command(std::string(HSURE_DATA_EXE) + " board --rig " + kRig + quiet_rig + " --board " + kBoard +
                  " --poses 12 --seed 5 --max-tilt-deg 40 --calib " + (dir / "lens.yaml").string() + " --out " + caps);
  ASSERT_EQ(r.code, 0) << r.output;
  const fpp::Calibration truth = fpp::load_calibration(caps + "/truth.yaml");
  ASSERT_TRUE(truth.camera.has_distortion() && truth.projector.has_distortion());
  // The largest distance, over a grid across the image, between where the
  // truth and the recovered calibration put the same normalised point.
  auto largest_px = [](const fpp::DeviceModel& t, const fpp::DeviceModel& g) {
    std::vector<cv::Point2d> pixels, normalised;
    for (int a = 0; a <= 8; ++a)
      for (int b = 0; b <= 8; ++b) pixels.emplace_back(a * (t.size.width - 1) / 8.0, b * (t.size.height - 1) / 8.0);
    cv::undistortPoints(pixels, normalised, cv::Mat(t.K), t.dist, cv::noArray(), cv::noArray(),
                        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-12));
    std::vector<cv::Point3d> rays;
    for (const auto& n : normalised) rays.emplace_back(n.x, n.y, 1.0);
    std::vector<cv::Point2d> back;
    cv::projectPoints(rays, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Mat(g.K), g.dist, back);
    double worst = 0;
    for (std::size_t k = 0; k < pixels.size(); ++k) worst = std::max(worst, cv::norm(back[k] - pixels[k]));
    return worst;
  };
  // distortion model -> (camera, projector): the largest pixel error, k1
  std::map<std::string, std::pair<double, double>> px, k1;
  for (const std::string model : {"k1", "none"}) {
    const std::string out = (dir / ("calib-" + model + ".yaml")).string();
    r = run_command(std::string(HSURE_CALIB_EXE) + " --captures " + caps + " --board " + kBoard + " --rig " + kRig +
                    " --distortion " + model + " --out " + out);
    ASSERT_EQ(r.code, 0) << r.output;
    const fpp::Calibration got = fpp::load_calibration(out);
    px[model] = {largest_px(truth.camera, got.camera), largest_px(truth.projector, got.projector)};
    k1[model] = {got.camera.dist.empty() ? 0.0 : got.camera.dist.at<double>(0),
                 got.projector.dist.empty() ? 0.0 : got.projector.dist.at<double>(0)};
    std::printf(
        "distortion %s: camera off by up to %.3f px (k1 %.4f, truth %.4f), projector by up to %.3f px (k1 "
        "%.4f, truth %.4f)\n",
        model.c_str(), px[model].first, k1[model].first, truth.camera.dist.at<double>(0), px[model].second,
        k1[model].second, truth.projector.dist.at<double>(0));
  }
  // Within a pixel everywhere, the image corners (beyond every feature of
  // this 102 mm field) included: what is left is the principal point's and
  // focal length's own error of a noise-free calibration (0.2-0.25 px and
  // 0.06-0.08% here) and k1's, within 15%. k1 k2 fit the features as well
  // but extrapolate to the corners by 2.6 and 12 px: k2 is not determined by
  // a field this narrow (docs/calibration.md).
  EXPECT_LT(px["k1"].first, 1.0);
  EXPECT_LT(px["k1"].second, 1.0);
  EXPECT_NEAR(k1["k1"].first, truth.camera.dist.at<double>(0), 0.15 * std::abs(truth.camera.dist.at<double>(0)));
  EXPECT_NEAR(k1["k1"].second, truth.projector.dist.at<double>(0), 0.15 * std::abs(truth.projector.dist.at<double>(0)));
  EXPECT_GT(px["none"].first, 2.0);
  EXPECT_GT(px["none"].second, 2.0);
  fs::remove_all(dir);
}

TEST(Calib, CharucoBoardsCalibrateFromPartialViews) {
  // The noisy rig, nine poses of the ChArUco board; in one pose a third of
  // the board is hidden (dark in every frame): it still counts with the
  // corners it shows.
  const fs::path dir = kDir / "charuco";
  fs::remove_all(dir);
  const std::string caps = (dir / "captures").string(), out = (dir / "calib.yaml").string(),
                    board = HSURE_SOURCE_DIR "/configs/boards/charuco-256.yaml";
  auto r = run_command(std::string(HSURE_DATA_EXE) + " board --rig " + kRig + " --board " + board +
                       " --poses 9 --seed 3 --max-tilt-deg 40 --out " + caps);
  ASSERT_EQ(r.code, 0) << r.output;
  for (const auto& e : fs::recursive_directory_iterator(dir / "captures" / "pose_04")) {
    if (e.path().extension() != ".png") continue;
    cv::Mat img = cv::imread(e.path().string(), cv::IMREAD_UNCHANGED);
    img.colRange(0, img.cols / 2).setTo(8);
    ASSERT_TRUE(cv::imwrite(e.path().string(), img));
  }
  r = run_command(std::string(HSURE_CALIB_EXE) + " --captures " + caps + " --board " + board + " --rig " + kRig +
                  " --distortion k1k2 --out " + out);
  ASSERT_EQ(r.code, 0) << r.output;
  const auto rep = nlohmann::json::parse(std::ifstream(dir / "calib.report.json"));
  EXPECT_EQ(rep["poses_used"], 9);
  EXPECT_LT(rep["joint_rms_px"].get<double>(), 0.3);
  const auto& partial = rep["poses"][4];
  EXPECT_TRUE(partial["used"].get<bool>());
  EXPECT_GE(partial["feature_ids"].size(), 6u);
  EXPECT_LT(partial["feature_ids"].size(), 24u);
  const fpp::Calibration got = fpp::load_calibration(out), truth = fpp::load_calibration(caps + "/truth.yaml");
  for (const auto& [g, t] : {std::pair{got.camera, truth.camera}, std::pair{got.projector, truth.projector}}) {
    EXPECT_NEAR(g.K(0, 0), t.K(0, 0), 0.005 * t.K(0, 0));
    EXPECT_NEAR(g.K(1, 1), t.K(1, 1), 0.005 * t.K(1, 1));
  }
  const cv::Matx33d R_truth = truth.projector.R * truth.camera.R.t();
  const cv::Vec3d T_truth = truth.projector.t - R_truth * truth.camera.t;
  EXPECT_LT(rotation_deg(got.projector.R, R_truth), 0.1);
  // 1% (the chessboard's test: 0.5%): 24 corners per pose instead of 35, and half of one pose hidden.
  EXPECT_LT(cv::norm(got.projector.t - T_truth), 0.01 * cv::norm(T_truth));
  std::printf(
      "ChArUco, 9 poses (one half hidden, %zu of 24 corners): camera fx %.3f (truth %.3f), projector fx %.3f "
      "(%.3f), joint RMS %.4f px\n",
      partial["feature_ids"].size(), got.camera.K(0, 0), truth.camera.K(0, 0), got.projector.K(0, 0),
      truth.projector.K(0, 0), rep["joint_rms_px"].get<double>());
  fs::remove_all(dir);
}

TEST(Calib, ThePatternExportHoldsTheCalibrationSequence) {
  const fs::path out = kDir / "pattern";
  const auto r =
      run_command(std::string(HSURE_DATA_EXE) + " pattern --rig " + kRig + " --calibration --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.output;
  // White, then 9 + 6 + 6 phase steps along each projector axis.
  int n = 0;
  for (const auto& e : fs::recursive_directory_iterator(out / "calibration")) n += e.is_regular_file();
  EXPECT_EQ(n, 1 + 2 * (9 + 6 + 6));
  const cv::Mat rows = cv::imread((out / "calibration" / "rows" / "high_00.png").string(), cv::IMREAD_GRAYSCALE);
  const cv::Mat cols = cv::imread((out / "calibration" / "cols" / "high_00.png").string(), cv::IMREAD_GRAYSCALE);
  ASSERT_EQ(rows.size(), cv::Size(320, 400));
  // Along rows the image is constant across a row; along cols, down a column.
  EXPECT_EQ(cv::countNonZero(rows.row(10) != rows.at<uchar>(10, 0)), 0);
  EXPECT_EQ(cv::countNonZero(cols.col(10) != cols.at<uchar>(0, 10)), 0);
  EXPECT_GT(cv::countNonZero(rows.col(10) != rows.at<uchar>(0, 10)), 0);
  fs::remove_all(out);
}
