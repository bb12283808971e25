#include "calib/calibrate.h"

#include <opencv2/aruco/charuco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <limits>
#include <numeric>

#include "fpp/image_io.h"
#include "fpp/psp.h"
#include "fpp/tpu.h"
#include "util/error.h"
#include "util/version.h"

namespace hsure::calib {

namespace fs = std::filesystem;

namespace {

// Each distortion model and the OpenCV flags that leave only its terms free.
struct DistortionModel {
  const char* name;
  int flags;
};
constexpr std::array<DistortionModel, 5> kDistortionModels{{
    {"none", cv::CALIB_FIX_K1 | cv::CALIB_FIX_K2 | cv::CALIB_FIX_K3 | cv::CALIB_ZERO_TANGENT_DIST},
    {"k1", cv::CALIB_FIX_K2 | cv::CALIB_FIX_K3 | cv::CALIB_ZERO_TANGENT_DIST},
    {"k1k2", cv::CALIB_FIX_K3 | cv::CALIB_ZERO_TANGENT_DIST},
    {"k1k2p1p2", cv::CALIB_FIX_K3},
    {"k1k2p1p2k3", 0},
}};

const DistortionModel* find_distortion_model(const std::string& name) {
  for (const auto& m : kDistortionModels)
    if (name == m.name) return &m;
  return nullptr;
}

}  // namespace

std::vector<std::string> distortion_models() {
  std::vector<std::string> names;
  names.reserve(kDistortionModels.size());
  for (const auto& m : kDistortionModels) names.emplace_back(m.name);
  return names;
}

void CalibOptions::Check() const {
  check(min_poses >= 3, "the minimum number of poses must be at least 3 (OpenCV needs 3 views of a plane)");
  check(window_px >= 1 && window_px <= 50, "the phase-fit window must be 1-50 camera pixels");
  check(min_window_pixels >= 3, "the phase fit needs at least 3 pixels");
  check(amplitude_threshold >= 0 && amplitude_threshold < 1, "the amplitude threshold must be in [0, 1)");
  check(min_pose_spread_deg >= 0 && min_pose_spread_deg < 90, "the pose spread must be in [0, 90) degrees");
  if (find_distortion_model(distortion) == nullptr) {
    std::string names;
    for (const auto& name : distortion_models()) names += (names.empty() ? "" : ", ") + name;
    throw Error("distortion '" + distortion + "' is not one of " + names);
  }
}

namespace {

const float kNaN = std::numeric_limits<float>::quiet_NaN();

// A capture as a single-channel image and the intensity of a saturated pixel.
std::pair<cv::Mat, double> read_capture(const std::string& path) {
  cv::Mat img = fpp::read_image(path);
  if (img.channels() == 3) cv::cvtColor(img, img, cv::COLOR_BGR2GRAY);
  if (img.channels() == 4) cv::cvtColor(img, img, cv::COLOR_BGRA2GRAY);
  check(img.channels() == 1, "capture '" + path + "' has " + std::to_string(img.channels()) + " channels");
  check(img.depth() == CV_8U || img.depth() == CV_16U,
        "capture '" + path + "' must be an 8- or 16-bit image (as the camera records it)");
  return {img, img.depth() == CV_8U ? 255.0 : 65535.0};
}

// A ChArUco pose needs this many corners (two of them at least, with their
// markers, for OpenCV to interpolate any).
constexpr int kMinCharucoCorners = 6;

// The board's features in the white frame and their indices into
// board.object_points() (all of them, in order, except for ChArUco).
bool detect(const cv::Mat& white, const data::BoardConfig& board, std::vector<cv::Point2f>& points,
            std::vector<int>& ids) {
  cv::Mat gray = white;
  if (gray.depth() != CV_8U) gray.convertTo(gray, CV_8U, 255.0 / 65535.0);
  bool found = false;
  if (board.pattern == data::BoardPattern::Charuco) {
    const auto dict = data::aruco_dictionary(board.dictionary);
    const auto charuco =
        cv::aruco::CharucoBoard::create(board.cols + 1, board.rows + 1, static_cast<float>(board.spacing_mm),
                                        static_cast<float>(board.marker_ratio * board.spacing_mm), dict);
    std::vector<std::vector<cv::Point2f>> markers;
    std::vector<int> marker_ids;
    cv::aruco::detectMarkers(gray, dict, markers, marker_ids);
    if (marker_ids.empty()) return false;
    cv::aruco::interpolateCornersCharuco(markers, marker_ids, gray, charuco, points, ids);
    if (static_cast<int>(ids.size()) < kMinCharucoCorners) return false;
    // OpenCV's own refinement of the interpolated corners leaves 0.2 px
    // (noise-free); a 5 x 5 window takes them to below 0.1 px, while larger
    // windows reach the markers' edges and pull the corners off (0.65 px at
    // half a square).
    cv::cornerSubPix(gray, points, {2, 2}, {-1, -1},
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-4));
    return true;
  }
  if (board.pattern == data::BoardPattern::Chessboard) {
    found = cv::findChessboardCornersSB(gray, board.pattern_size(), points,
                                        cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY);
  } else {
    // Dark circles on a light board, down to a few pixels across.
    cv::SimpleBlobDetector::Params p;
    p.minArea = 4;
    p.maxArea = static_cast<float>(gray.total()) / 16;
    p.minDistBetweenBlobs = 2;
    const auto detector = cv::SimpleBlobDetector::create(p);
    const int flags =
        board.pattern == data::BoardPattern::Circles ? cv::CALIB_CB_SYMMETRIC_GRID : cv::CALIB_CB_ASYMMETRIC_GRID;
    found = cv::findCirclesGrid(gray, board.pattern_size(), points, flags, detector);
  }
  ids.resize(points.size());
  std::iota(ids.begin(), ids.end(), 0);
  return found;
}

std::vector<cv::Point3f> subset(const std::vector<cv::Point3f>& object, const std::vector<int>& ids) {
  std::vector<cv::Point3f> out;
  out.reserve(ids.size());
  for (int i : ids) out.push_back(object.at(static_cast<std::size_t>(i)));
  return out;
}

double rms(const std::vector<double>& e) {
  double s = 0;
  for (double v : e) s += v * v;
  return e.empty() ? 0.0 : std::sqrt(s / static_cast<double>(e.size()));
}

// The points reprojected with pose (R, t) and the device model; their distances to the observed ones.
std::vector<double> residuals(const std::vector<cv::Point3f>& object, const std::vector<cv::Point2f>& observed,
                              const cv::Matx33d& R, const cv::Vec3d& t, const cv::Mat& K, const cv::Mat& D,
                              std::vector<cv::Point2f>& projected) {
  cv::Vec3d rvec;
  cv::Rodrigues(R, rvec);
  cv::projectPoints(object, rvec, t, K, D, projected);
  std::vector<double> e;
  for (std::size_t i = 0; i < observed.size(); ++i) e.push_back(cv::norm(projected[i] - observed[i]));
  return e;
}

double angle_deg(const cv::Vec3d& a, const cv::Vec3d& b) {
  return std::acos(std::clamp(std::abs(a.dot(b)) / (cv::norm(a) * cv::norm(b)), -1.0, 1.0)) * 180.0 / M_PI;
}

fpp::DeviceModel device(const cv::Mat& K, const cv::Mat& D, const cv::Matx33d& R, const cv::Vec3d& t,
                        const cv::Size& size) {
  fpp::DeviceModel d;
  d.K = cv::Matx33d(K);
  D.reshape(1, 1).convertTo(d.dist, CV_64F);
  d.R = R;
  d.t = t;
  d.size = size;
  return d;
}

}  // namespace

ProjectorMaps projector_maps(const std::string& pose_dir, const fpp::FringeSet& fringes, const cv::Size& camera_size,
                             const CalibOptions& o) {
  ProjectorMaps maps;
  for (const auto axis : {fpp::PhaseAxis::Rows, fpp::PhaseAxis::Cols}) {
    const fpp::FringeSet f = data::fringes_along(fringes, axis);
    const std::size_t n = f.num_frequencies();
    std::vector<std::vector<cv::Mat>> frames(n);
    double full_scale = 255.0;
    for (std::size_t i = 0; i < n; ++i)
      for (int m = 0; m < f.psp_steps[i]; ++m) {
        const std::string path = (fs::path(pose_dir) / data::calibration_frame_name(axis, i, n, m)).string();
        check(fs::is_regular_file(path), "missing " + data::calibration_frame_name(axis, i, n, m));
        auto [img, scale] = read_capture(path);
        check(img.size() == camera_size, "'" + path + "' is " + std::to_string(img.cols) + "x" +
                                             std::to_string(img.rows) + " but the rig's camera is " +
                                             std::to_string(camera_size.width) + "x" +
                                             std::to_string(camera_size.height));
        full_scale = scale;
        frames[i].push_back(img);
      }
    const auto results = fpp::psp_all(frames, full_scale);
    cv::Mat mask(camera_size, CV_8U, cv::Scalar(255));
    std::vector<cv::Mat> wrapped;
    for (const auto& r : results) {
      cv::bitwise_and(mask, fpp::amplitude_mask(r, o.amplitude_threshold, full_scale), mask);
      wrapped.push_back(r.phase);
    }
    const fpp::TpuResult t = fpp::unwrap(f, wrapped, mask);
    // Projector pixel coordinate from the finest absolute phase (FringeSet::phase_at inverted).
    cv::Mat coord = t.absolute[0] * (f.phase_length() / (2.0 * M_PI * f.fringe_counts[0]));
    (axis == fpp::PhaseAxis::Rows ? maps.y : maps.x) = coord;
  }
  return maps;
}

std::vector<cv::Point2f> projector_points(const ProjectorMaps& maps, const std::vector<cv::Point2f>& camera_points,
                                          const CalibOptions& o) {
  std::vector<cv::Point2f> out;
  const int r = static_cast<int>(std::ceil(o.window_px));
  for (const auto& p : camera_points) {
    std::vector<std::array<double, 4>> rows;  // dx, dy, x, y
    for (int v = static_cast<int>(std::round(p.y)) - r; v <= static_cast<int>(std::round(p.y)) + r; ++v)
      for (int u = static_cast<int>(std::round(p.x)) - r; u <= static_cast<int>(std::round(p.x)) + r; ++u) {
        if (u < 0 || v < 0 || u >= maps.x.cols || v >= maps.x.rows) continue;
        const double dx = u - p.x, dy = v - p.y;
        if (dx * dx + dy * dy > o.window_px * o.window_px) continue;
        const float x = maps.x.at<float>(v, u), y = maps.y.at<float>(v, u);
        if (std::isfinite(x) && std::isfinite(y)) rows.push_back({dx, dy, x, y});
      }
    if (static_cast<int>(rows.size()) < o.min_window_pixels) {
      out.emplace_back(kNaN, kNaN);
      continue;
    }
    Eigen::MatrixXd A(rows.size(), 3);
    Eigen::MatrixXd b(rows.size(), 2);
    for (std::size_t k = 0; k < rows.size(); ++k) {
      A.row(static_cast<Eigen::Index>(k)) << 1.0, rows[k][0], rows[k][1];
      b.row(static_cast<Eigen::Index>(k)) << rows[k][2], rows[k][3];
    }
    const Eigen::MatrixXd coef = A.colPivHouseholderQr().solve(b);
    out.emplace_back(static_cast<float>(coef(0, 0)), static_cast<float>(coef(0, 1)));
  }
  return out;
}

CalibResult calibrate_from_captures(const std::string& captures_dir, const data::BoardConfig& board,
                                    const data::RigConfig& rig, const CalibOptions& o) {
  o.Check();
  board.Check();
  rig.fringes.CheckPhaseShifting();
  check(fs::is_directory(captures_dir), "captures folder '" + captures_dir + "' does not exist");
  const cv::Size camera_size(rig.sampling.camera_width, rig.sampling.camera_height),
      projector_size(rig.fringes.projector_width, rig.fringes.projector_height);
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(captures_dir))
    if (e.is_directory()) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  check(!names.empty(), "captures folder '" + captures_dir +
                            "' holds no pose folders: put each pose's captures in a folder of its own "
                            "(docs/calibration.md)");

  CalibResult result;
  const auto object = board.object_points();
  std::vector<std::vector<cv::Point3f>> obj;
  std::vector<std::vector<cv::Point2f>> cam, proj;
  std::vector<std::size_t> used;
  for (const auto& name : names) {
    PoseResult pose;
    pose.name = name;
    const fs::path dir = fs::path(captures_dir) / name;
    try {
      const std::string white_path = (dir / "white.png").string();
      check(fs::is_regular_file(white_path), "no white.png");
      const auto [white, scale] = read_capture(white_path);
      check(white.size() == camera_size, "white.png is " + std::to_string(white.cols) + "x" +
                                             std::to_string(white.rows) + " but the rig's camera is " +
                                             std::to_string(camera_size.width) + "x" +
                                             std::to_string(camera_size.height));
      check(detect(white, board, pose.camera_points, pose.feature_ids),
            "the " + data::to_string(board.pattern) + " (" + std::to_string(board.cols) + " x " +
                std::to_string(board.rows) + ") was not found in white.png" +
                (board.pattern == data::BoardPattern::Charuco
                     ? " (at least " + std::to_string(kMinCharucoCorners) + " corners with their markers)"
                     : ""));
      const ProjectorMaps maps = projector_maps(dir.string(), rig.fringes, camera_size, o);
      pose.projector_points = projector_points(maps, pose.camera_points, o);
      const auto missing = std::count_if(pose.projector_points.begin(), pose.projector_points.end(),
                                         [](const cv::Point2f& p) { return !std::isfinite(p.x); });
      if (board.pattern == data::BoardPattern::Charuco) {
        // Corners are named: those without a phase are dropped, the rest kept.
        for (std::size_t i = pose.projector_points.size(); i-- > 0;)
          if (!std::isfinite(pose.projector_points[i].x)) {
            pose.projector_points.erase(pose.projector_points.begin() + static_cast<std::ptrdiff_t>(i));
            pose.camera_points.erase(pose.camera_points.begin() + static_cast<std::ptrdiff_t>(i));
            pose.feature_ids.erase(pose.feature_ids.begin() + static_cast<std::ptrdiff_t>(i));
          }
        check(static_cast<int>(pose.feature_ids.size()) >= kMinCharucoCorners,
              "only " + std::to_string(pose.feature_ids.size()) + " corners have a phase (" + std::to_string(missing) +
                  " lie in shadow, too little modulation or saturation)");
      } else {
        check(missing == 0, "the phase is missing at " + std::to_string(missing) + " of " +
                                std::to_string(pose.projector_points.size()) +
                                " features (shadow, too little modulation or saturation around them)");
      }
      pose.used = true;
      used.push_back(result.poses.size());
      obj.push_back(subset(object, pose.feature_ids));
      cam.push_back(pose.camera_points);
      proj.push_back(pose.projector_points);
    } catch (const Error& e) {
      pose.skipped_because = e.what();
    }
    result.poses.push_back(pose);
  }
  std::string skipped;
  for (const auto& p : result.poses)
    if (!p.used) skipped += "\n  " + p.name + ": " + p.skipped_because;
  check(static_cast<int>(used.size()) >= o.min_poses,
        "only " + std::to_string(used.size()) + " of " + std::to_string(names.size()) + " poses are usable, at least " +
            std::to_string(o.min_poses) +
            " are needed: recapture the board so that it is whole in view, lit and sharp" +
            (skipped.empty() ? "" : "; skipped:" + skipped));

  const int flags = find_distortion_model(o.distortion)->flags;
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, 200, 1e-12);
  cv::Mat Kc, Dc, Kp, Dp;
  std::vector<cv::Mat> rvecs, tvecs, prvecs, ptvecs;
  const std::string recapture = "recapture with the board tilted by 10-30 degrees in different directions";
  try {
    result.camera_rms_px = cv::calibrateCamera(obj, cam, camera_size, Kc, Dc, rvecs, tvecs, flags, criteria);
    result.projector_rms_px = cv::calibrateCamera(obj, proj, projector_size, Kp, Dp, prvecs, ptvecs, flags, criteria);
  } catch (const cv::Exception& e) {
    throw Error("OpenCV cannot calibrate from these " + std::to_string(used.size()) + " poses (" + e.err +
                "); they may be too alike: " + recapture);
  }

  // Board poses that all share one orientation leave focal length and
  // distance entangled: refuse them before OpenCV returns a wrong answer.
  double spread = 0;
  for (std::size_t a = 0; a < rvecs.size(); ++a)
    for (std::size_t b = a + 1; b < rvecs.size(); ++b) {
      cv::Matx33d Ra, Rb;
      cv::Rodrigues(rvecs[a], Ra);
      cv::Rodrigues(rvecs[b], Rb);
      spread = std::max(spread, angle_deg(Ra * cv::Vec3d(0, 0, 1), Rb * cv::Vec3d(0, 0, 1)));
    }
  check(spread >= o.min_pose_spread_deg,
        "the board poses are nearly parallel (the largest angle between two board normals is " +
            std::to_string(spread) + " degrees, below " + std::to_string(o.min_pose_spread_deg) + "): " + recapture);

  cv::Mat R, T, E, F;
  result.stereo_rms_px = cv::stereoCalibrate(obj, cam, proj, Kc, Dc, Kp, Dp, camera_size, R, T, E, F,
                                             cv::CALIB_FIX_INTRINSIC | flags, criteria);
  // Joint refinement of both devices' intrinsics with the extrinsics: kept
  // when it lowers the reprojection error (it should, having more freedom).
  cv::Mat Kc2 = Kc.clone(), Dc2 = Dc.clone(), Kp2 = Kp.clone(), Dp2 = Dp.clone(), R2 = R.clone(), T2 = T.clone();
  result.joint_rms_px = cv::stereoCalibrate(obj, cam, proj, Kc2, Dc2, Kp2, Dp2, camera_size, R2, T2, E, F,
                                            cv::CALIB_USE_INTRINSIC_GUESS | flags, criteria);
  if (result.joint_rms_px <= result.stereo_rms_px) {
    Kc = Kc2, Dc = Dc2, Kp = Kp2, Dp = Dp2, R = R2, T = T2;
  }

  fpp::Calibration& c = result.calibration;
  c.camera = device(Kc, Dc, cv::Matx33d::eye(), {0, 0, 0}, camera_size);
  c.projector = device(Kp, Dp, cv::Matx33d(R), cv::Vec3d(T), projector_size);
  c.axis = rig.fringes.axis;
  c.fringe_count = rig.fringes.fringe_counts.front();

  // Per pose: the board's pose in the camera from the final camera model,
  // and each feature's residual in both devices.
  for (std::size_t k : used) {
    PoseResult& p = result.poses[k];
    cv::Vec3d rvec, tvec;
    const std::vector<cv::Point3f> features = subset(object, p.feature_ids);
    cv::solvePnP(features, p.camera_points, Kc, Dc, rvec, tvec);
    cv::Rodrigues(rvec, p.R);
    p.t = tvec;
    p.camera_errors_px = residuals(features, p.camera_points, p.R, p.t, Kc, Dc, p.camera_reprojected);
    p.projector_errors_px = residuals(features, p.projector_points, c.projector.R * p.R,
                                      c.projector.R * p.t + c.projector.t, Kp, Dp, p.projector_reprojected);
    p.camera_rms_px = rms(p.camera_errors_px);
    p.projector_rms_px = rms(p.projector_errors_px);
  }

  // The reference plane: the board plane of the chosen pose, heights positive towards the camera.
  std::size_t ref = used.front();
  if (!o.reference_pose.empty()) {
    const auto it =
        std::find_if(used.begin(), used.end(), [&](std::size_t k) { return result.poses[k].name == o.reference_pose; });
    check(it != used.end(), "reference pose '" + o.reference_pose + "' is not among the usable poses");
    ref = *it;
  }
  const PoseResult& rp = result.poses[ref];
  cv::Vec3d n = rp.R * cv::Vec3d(0, 0, 1);
  double d = -n.dot(rp.t);
  if (d < 0) n = -n, d = -d;
  c.reference_plane = {n[0], n[1], n[2], d};
  result.reference_pose = rp.name;
  c.Check();
  return result;
}

nlohmann::json CalibResult::report() const {
  nlohmann::json j;
  j["hsure_version"] = version();
  j["git_commit"] = git_commit();
  j["camera_rms_px"] = camera_rms_px;
  j["projector_rms_px"] = projector_rms_px;
  j["stereo_rms_px"] = stereo_rms_px;
  j["joint_rms_px"] = joint_rms_px;
  j["reference_pose"] = reference_pose;
  const auto& c = calibration;
  j["camera"] = {
      {"fx", c.camera.K(0, 0)}, {"fy", c.camera.K(1, 1)}, {"cx", c.camera.K(0, 2)}, {"cy", c.camera.K(1, 2)}};
  j["projector"] = {{"fx", c.projector.K(0, 0)},
                    {"fy", c.projector.K(1, 1)},
                    {"cx", c.projector.K(0, 2)},
                    {"cy", c.projector.K(1, 2)}};
  j["baseline_mm"] = cv::norm(c.projector.t);
  int n_used = 0;
  for (const auto& p : poses) {
    nlohmann::json q = {{"name", p.name}, {"used", p.used}};
    if (!p.used) {
      q["skipped_because"] = p.skipped_because;
    } else {
      ++n_used;
      q["camera_rms_px"] = p.camera_rms_px;
      q["projector_rms_px"] = p.projector_rms_px;
      q["feature_ids"] = p.feature_ids;
      q["camera_errors_px"] = p.camera_errors_px;
      q["projector_errors_px"] = p.projector_errors_px;
      cv::Vec3d n = p.R * cv::Vec3d(0, 0, 1);
      q["board_tilt_deg"] = angle_deg(n, {0, 0, 1});
      q["board_distance_mm"] = cv::norm(p.t);
    }
    j["poses"].push_back(q);
  }
  j["poses_used"] = n_used;
  return j;
}

std::string to_opencv_stereo_yaml(const fpp::Calibration& c) {
  c.Check();
  cv::FileStorage fs(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
  // R and T of the projector relative to the camera, as stereoCalibrate writes them.
  const cv::Matx33d R = c.projector.R * c.camera.R.t();
  const cv::Vec3d T = c.projector.t - R * c.camera.t;
  fs << "K1" << cv::Mat(c.camera.K) << "D1" << (c.camera.dist.empty() ? cv::Mat::zeros(1, 5, CV_64F) : c.camera.dist);
  fs << "K2" << cv::Mat(c.projector.K) << "D2"
     << (c.projector.dist.empty() ? cv::Mat::zeros(1, 5, CV_64F) : c.projector.dist);
  fs << "R" << cv::Mat(R) << "T" << cv::Mat(T);
  fs << "size1" << std::vector<int>{c.camera.size.width, c.camera.size.height};
  fs << "size2" << std::vector<int>{c.projector.size.width, c.projector.size.height};
  fs << "phase_axis" << fpp::to_string(c.axis) << "fringe_count" << c.fringe_count;
  return fs.releaseAndGetString();
}

void write_residual_images(const CalibResult& result, const std::string& captures_dir, const std::string& out_dir) {
  fs::create_directories(out_dir);
  const int zoom = 4;
  for (const auto& p : result.poses) {
    if (!p.used) continue;
    auto [white, scale] = read_capture((fs::path(captures_dir) / p.name / "white.png").string());
    cv::Mat gray, big;
    white.convertTo(gray, CV_8U, 255.0 / scale);
    cv::resize(gray, big, {}, zoom, zoom, cv::INTER_NEAREST);
    cv::cvtColor(big, big, cv::COLOR_GRAY2BGR);
    // Each feature (green) and its camera (red) and projector (blue)
    // residuals, magnified 20 times.
    for (std::size_t i = 0; i < p.camera_points.size(); ++i) {
      const cv::Point2f at = p.camera_points[i] * zoom;
      cv::line(big, at, at + 20 * zoom * (p.camera_reprojected[i] - p.camera_points[i]), {0, 0, 255}, 1, cv::LINE_AA);
      cv::line(big, at, at + 20 * zoom * (p.projector_reprojected[i] - p.projector_points[i]), {255, 0, 0}, 1,
               cv::LINE_AA);
      cv::circle(big, at, 2, {0, 200, 0}, -1, cv::LINE_AA);
    }
    fpp::write_png8((fs::path(out_dir) / (p.name + ".png")).string(), big);
  }
}

}  // namespace hsure::calib
