#include "fpp/triangulation.h"

#include <opencv2/calib3d.hpp>

#include <atomic>
#include <cmath>
#include <limits>

#include "util/error.h"

namespace hsure::fpp {

cv::Vec3d triangulate_point(const cv::Matx34d& Pc, const cv::Matx34d& Pp, bool rows, double u, double v, double c) {
  const int k = rows ? 1 : 0;
  cv::Matx33d A;
  cv::Vec3d b;
  for (int j = 0; j < 3; ++j) {
    A(0, j) = Pc(0, j) - u * Pc(2, j);
    A(1, j) = Pc(1, j) - v * Pc(2, j);
    A(2, j) = Pp(k, j) - c * Pp(2, j);
  }
  b[0] = -(Pc(0, 3) - u * Pc(2, 3));
  b[1] = -(Pc(1, 3) - v * Pc(2, 3));
  b[2] = -(Pp(k, 3) - c * Pp(2, 3));
  const double det = cv::determinant(A);
  if (!(std::abs(det) > 1e-300)) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    return {nan, nan, nan};
  }
  return A.inv(cv::DECOMP_LU) * b;
}

TriangulationResult triangulate(const Calibration& calib, const cv::Mat& absolute_phase, const cv::Mat& mask) {
  calib.Check();
  check(!absolute_phase.empty() && absolute_phase.channels() == 1 &&
            (absolute_phase.depth() == CV_32F || absolute_phase.depth() == CV_64F),
        "the absolute phase must be a single-channel float32 map");
  check(absolute_phase.size() == calib.camera.size,
        "the phase map is " + std::to_string(absolute_phase.cols) + "x" + std::to_string(absolute_phase.rows) +
            " but the calibrated camera is " + std::to_string(calib.camera.size.width) + "x" +
            std::to_string(calib.camera.size.height) + ": crop or resize the phase map to the camera resolution");
  check(mask.empty() || (mask.type() == CV_8U && mask.size() == absolute_phase.size()),
        "the mask must be an 8-bit map of the phase map's size");
  cv::Mat phase;
  absolute_phase.convertTo(phase, CV_64F);
  const cv::Size size = phase.size();
  const bool rows = calib.axis == PhaseAxis::Rows;
  const cv::Matx34d Pc = calib.camera.P(), Pp = calib.projector.P();

  // Ideal (undistorted) camera pixel coordinates for every pixel.
  cv::Mat ideal(size, CV_64FC2);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) ideal.at<cv::Vec2d>(y, x) = {double(x), double(y)};
  if (calib.camera.has_distortion()) {
    cv::Mat pts = ideal.reshape(2, size.area()), out;
    cv::undistortPoints(pts, out, cv::Mat(calib.camera.K), calib.camera.dist, cv::noArray(), cv::Mat(calib.camera.K));
    ideal = out.reshape(2, size.height);
  }

  TriangulationResult r;
  const float nanf = std::numeric_limits<float>::quiet_NaN();
  r.xyz = cv::Mat(size, CV_32FC3, cv::Scalar(nanf, nanf, nanf));
  r.height_mm = cv::Mat(size, CV_32F, cv::Scalar(nanf));
  r.valid = cv::Mat::zeros(size, CV_8U);
  std::atomic<int> count{0};
  const bool proj_dist = calib.projector.has_distortion();
  cv::parallel_for_(cv::Range(0, size.height), [&](const cv::Range& range) {
    int local = 0;
    for (int y = range.start; y < range.end; ++y)
      for (int x = 0; x < size.width; ++x) {
        const double phi = phase.at<double>(y, x);
        if (!std::isfinite(phi) || (!mask.empty() && mask.at<uchar>(y, x) == 0)) continue;
        const cv::Vec2d uv = ideal.at<cv::Vec2d>(y, x);
        const double c_meas = calib.projector_coordinate(phi);
        double c = c_meas;
        cv::Vec3d X = triangulate_point(Pc, Pp, rows, uv[0], uv[1], c);
        for (int it = 0; proj_dist && it < 20 && std::isfinite(X[0]); ++it) {
          const cv::Point2d p = calib.projector.project(X);
          const double err = c_meas - (rows ? p.y : p.x);
          if (std::abs(err) < 1e-9) break;
          c += err;
          X = triangulate_point(Pc, Pp, rows, uv[0], uv[1], c);
        }
        if (!std::isfinite(X[0]) || !std::isfinite(X[1]) || !std::isfinite(X[2])) continue;
        r.xyz.at<cv::Vec3f>(y, x) = cv::Vec3f(float(X[0]), float(X[1]), float(X[2]));
        r.height_mm.at<float>(y, x) = static_cast<float>(calib.height(X));
        r.valid.at<uchar>(y, x) = 255;
        ++local;
      }
    count += local;
  });
  r.num_valid = count;
  check(r.num_valid > 0, "no valid pixel to triangulate: the phase map is all NaN or fully masked");
  return r;
}

}  // namespace hsure::fpp
