#pragma once
// hsure-calib: camera-projector calibration from board captures, the
// projector treated as an inverse camera (docs/calibration.md). Per pose:
// the board's features found in the white frame, both absolute phases
// (phase shifting + temporal unwrapping along the projector rows and
// columns), each feature mapped to projector coordinates by a local plane
// fit of the phase around it; then OpenCV's calibrateCamera for each device
// and stereoCalibrate for both, refined jointly.
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "data/board.h"
#include "data/rig.h"
#include "fpp/calibration.h"

namespace hsure::calib {

// The names CalibOptions::distortion accepts, in order of more terms
// (none, k1, k1k2, k1k2p1p2, k1k2p1p2k3).
std::vector<std::string> distortion_models();

struct CalibOptions {
  int min_poses = 4;                  // fewer usable poses: an error that says what to recapture
  double window_px = 4.0;             // radius of the local phase fit around each feature, camera px
  int min_window_pixels = 12;         // valid phase pixels the fit needs on each axis
  double amplitude_threshold = 0.02;  // modulation / full scale below which a pixel has no phase
  double min_pose_spread_deg = 5.0;   // largest angle between two board normals must exceed this
  // Lens distortion estimated for both devices: "none" (a narrow field of
  // view, where distortion and focal length cannot be told apart), "k1"
  // (radial only, one term: what a field too narrow to separate k1 from k2
  // still determines), "k1k2", "k1k2p1p2" (the default: k3 is rarely observable from a few poses) or "k1k2p1p2k3".
  std::string distortion = "k1k2p1p2";
  std::string reference_pose;  // pose whose board plane becomes the reference plane ("" = the first used)
  void Check() const;
};

struct PoseResult {
  std::string name;
  bool used = false;
  std::string skipped_because;  // why not used
  std::vector<cv::Point2f> camera_points, projector_points;
  std::vector<int> feature_ids;  // each point's index into BoardConfig::object_points()
  // Each feature reprojected by the final models, and its distance to the observed point.
  std::vector<cv::Point2f> camera_reprojected, projector_reprojected;
  std::vector<double> camera_errors_px, projector_errors_px;
  double camera_rms_px = 0, projector_rms_px = 0;
  cv::Matx33d R = cv::Matx33d::eye();  // board -> camera
  cv::Vec3d t = {0, 0, 0};
};

struct CalibResult {
  fpp::Calibration calibration;  // the camera frame is the world frame
  std::vector<PoseResult> poses;
  double camera_rms_px = 0, projector_rms_px = 0;  // each device calibrated alone
  double stereo_rms_px = 0;                        // both, extrinsics only (intrinsics fixed)
  double joint_rms_px = 0;                         // both, refined jointly (the result)
  std::string reference_pose;
  nlohmann::json report() const;
};

// The captures folder holds one folder per pose (docs/calibration.md). The
// rig gives the fringe set (counts, steps, unwrapping, projector size) and
// the camera size the captures must have.
CalibResult calibrate_from_captures(const std::string& captures_dir, const data::BoardConfig& board,
                                    const data::RigConfig& rig, const CalibOptions& options);

// Projector coordinates seen by each camera pixel of one pose (CV_32F, NaN
// where a pixel has no phase): x from the fringes along the columns, y from
// those along the rows. Throws when a frame is missing or of another size.
struct ProjectorMaps {
  cv::Mat x, y;
};
ProjectorMaps projector_maps(const std::string& pose_dir, const fpp::FringeSet& fringes, const cv::Size& camera_size,
                             const CalibOptions& options);

// Each camera point's projector coordinates from a plane fitted to the maps
// in a window around it (the phase is smooth on the board, while one pixel's
// phase is noisy and the point lies between pixels); NaN where the window
// holds too few pixels with a phase.
std::vector<cv::Point2f> projector_points(const ProjectorMaps& maps, const std::vector<cv::Point2f>& camera_points,
                                          const CalibOptions& options);

// The OpenCV stereo keys (K1, D1, K2, D2, R, T, size1, size2) that load_calibration also reads.
std::string to_opencv_stereo_yaml(const fpp::Calibration& calib);

// One PNG per pose: the white frame with each feature's camera residual (x 20).
void write_residual_images(const CalibResult& result, const std::string& captures_dir, const std::string& out_dir);

}  // namespace hsure::calib
