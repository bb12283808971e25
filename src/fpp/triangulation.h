#pragma once
// Triangulation by the 3x3 solve of docs/method.md section 6: for camera pixel
// (u, v) and projector coordinate c along the phase axis,
//   (Pc_1 - u Pc_3) X = 0,  (Pc_2 - v Pc_3) X = 0,  (Pp_k - c Pp_3) X = 0
// with k = 2 (rows, c = y_p) or 1 (cols, c = x_p). Camera distortion is
// removed from (u, v) first; projector distortion is handled by a
// fixed-point iteration on c (the distorted coordinate of the solved point
// must equal the measured one).
#include <opencv2/core.hpp>

#include "fpp/calibration.h"

namespace hsure::fpp {

struct TriangulationResult {
  cv::Mat xyz;        // CV_32FC3 world coordinates (mm), NaN where invalid
  cv::Mat height_mm;  // CV_32F signed distance to the reference plane, NaN where invalid
  cv::Mat valid;      // CV_8U
  int num_valid = 0;
};

// absolute_phase: CV_32F (or CV_64F) map of the highest frequency at the
// camera resolution of the calibration; NaN pixels and pixels where mask is
// 0 are skipped. Throws when sizes disagree or no pixel is valid.
TriangulationResult triangulate(const Calibration& calib, const cv::Mat& absolute_phase,
                                const cv::Mat& mask = cv::Mat());

// One point: camera pixel (u, v) and projector coordinate c (distortion-free devices).
cv::Vec3d triangulate_point(const cv::Matx34d& Pc, const cv::Matx34d& Pp, bool rows, double u, double v, double c);

}  // namespace hsure::fpp
