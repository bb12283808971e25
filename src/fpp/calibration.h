#pragma once
// Camera-projector calibration model (docs/method.md section 6). World units are
// millimetres. Each device is a pinhole x_img ~ K [R | t] X_world with
// optional OpenCV lens distortion (k1 k2 p1 p2 [k3 ...]).
//
// Stored as YAML that cv::FileStorage reads (docs/calibration.md):
//   camera:    { K, dist, R, t, width, height }
//   projector: { K, dist, R, t, width, height }
//   phase_axis: rows | cols        (projector axis the phase encodes)
//   fringe_count: 64               (periods of the highest frequency over that axis)
//   reference_plane: [nx, ny, nz, d]  (optional; height = n.X + d, default [0,0,1,0])
// A file written by OpenCV's stereo calibration with the projector as the
// second camera is read too: K1 (or M1), D1, K2 (or M2), D2, R, T and the
// image sizes size1 / size2 ([width, height]); the camera frame is then the
// world frame (camera R = I, t = 0; projector R = R, t = T). phase_axis and
// fringe_count are still needed, in the file or from the caller.
#include <opencv2/core.hpp>
#include <optional>
#include <string>

#include "fpp/pattern.h"

namespace hsure::fpp {

// Rotation (world -> device) of a device at `eye` looking at `target`, its x
// axis along x_hint projected orthogonal to the viewing direction.
cv::Matx33d look_at(const cv::Vec3d& eye, const cv::Vec3d& target, const cv::Vec3d& x_hint);

struct DeviceModel {
  cv::Matx33d K = cv::Matx33d::eye();
  cv::Mat dist;  // empty or 1 x {4, 5, 8, 12, 14}, CV_64F
  cv::Matx33d R = cv::Matx33d::eye();
  cv::Vec3d t = {0, 0, 0};
  cv::Size size;
  cv::Matx34d P() const;
  bool has_distortion() const { return !dist.empty() && cv::countNonZero(dist) > 0; }
  // World point -> pixel (with distortion when present).
  cv::Point2d project(const cv::Vec3d& X) const;
  cv::Vec3d centre() const { return -(R.t() * t); }
  void Check(const std::string& name) const;
};

struct Calibration {
  DeviceModel camera;
  DeviceModel projector;
  PhaseAxis axis = PhaseAxis::Rows;
  double fringe_count = 64;  // F of the highest frequency
  cv::Vec4d reference_plane = {0, 0, 1, 0};
  void Check() const;
  // Projector coordinate along the phase axis from the absolute phase of the highest frequency.
  double projector_coordinate(double absolute_phase) const;
  double absolute_phase(double projector_coordinate) const;
  double height(const cv::Vec3d& X) const;
};

// The same rig expressed in the frame of its reference plane: origin where
// the camera's optical axis meets the plane, z along the plane's normal
// (towards the camera: heights are z), x along the camera's x axis projected
// onto the plane; reference_plane becomes [0, 0, 1, 0]. Every world point
// keeps its pixels in both devices and its height. The simulator places its
// scenes on z = 0, so it renders a measured calibration in this frame.
Calibration in_reference_frame(const Calibration& calib);

// Overrides applied after reading, e.g. from the command line.
struct CalibrationOverrides {
  std::optional<PhaseAxis> axis;
  std::optional<double> fringe_count;
};

Calibration load_calibration(const std::string& path, const CalibrationOverrides& overrides = {});
// Writes our schema with cv::FileStorage, atomically.
void save_calibration(const Calibration& calib, const std::string& path);
// The same YAML as a string (stored in dataset attributes), and back.
std::string calibration_to_yaml(const Calibration& calib);
Calibration calibration_from_yaml(const std::string& text, const std::string& name);

}  // namespace hsure::fpp
