#pragma once
// A camera-projector rig made in code for tests (no stored blobs).
// World: millimetres, z up, reference plane z = 0. The camera looks straight
// down from 300 mm; the projector sits 150 mm off along -y, tilted toward
// the origin, so the phase (projector rows) varies along the camera's rows.
#include <opencv2/core.hpp>

#include <cmath>

#include "fpp/calibration.h"

namespace hsure::test {

inline fpp::DeviceModel device(const cv::Vec3d& eye, const cv::Vec3d& target, const cv::Vec3d& x_hint, double f,
                               cv::Size size) {
  fpp::DeviceModel d;
  d.R = fpp::look_at(eye, target, x_hint);
  d.t = -(d.R * eye);
  d.K = cv::Matx33d(f, 0, 0.5 * (size.width - 1), 0, f, 0.5 * (size.height - 1), 0, 0, 1);
  d.size = size;
  return d;
}

// cam: camera resolution; projector 160 x 200 by default; pitch ~0.18 mm on z = 0.
inline fpp::Calibration make_rig(cv::Size cam = {128, 128}, cv::Size proj = {160, 200}, double fringe_count = 32) {
  fpp::Calibration c;
  c.camera = device({0, 0, 300}, {0, 0, 0}, {1, 0, 0}, 300.0 / 0.18, cam);
  const cv::Vec3d p_eye(0, -150, 260);
  c.projector = device(p_eye, {0, 0, 0}, {1, 0, 0}, cv::norm(p_eye) / 0.18, proj);
  c.axis = fpp::PhaseAxis::Rows;
  c.fringe_count = fringe_count;
  return c;
}

// World point where camera pixel (u, v) meets the plane z = a x + b y + c.
inline cv::Vec3d ray_plane(const fpp::Calibration& calib, double u, double v, double a, double b, double c) {
  const cv::Vec3d dir_cam = calib.camera.K.inv() * cv::Vec3d(u, v, 1);
  const cv::Vec3d dir = calib.camera.R.t() * dir_cam, o = calib.camera.centre();
  // o_z + s d_z = a (o_x + s d_x) + b (o_y + s d_y) + c
  const double s = (a * o[0] + b * o[1] + c - o[2]) / (dir[2] - a * dir[0] - b * dir[1]);
  return o + s * dir;
}

}  // namespace hsure::test
