#pragma once
// Hierarchical temporal phase unwrapping (docs/method.md section 5, with its index fix).
// Inputs are ordered high -> low frequency like everything in src/fpp; the
// lowest must have one period over the field (fringe count 1), so
// Phi_low = phi_low mod 2 pi, and for each next-higher frequency j
//   k_j = round(((F_j / F_(j-1)) Phi_(j-1) - phi_j) / (2 pi)),  Phi_j = phi_j + 2 pi k_j.
#include <opencv2/core.hpp>
#include <vector>

namespace hsure::fpp {

struct TpuResult {
  std::vector<cv::Mat> absolute;  // Phi_i, CV_32F, NaN where invalid; high -> low
  std::vector<cv::Mat> order;     // k_i, CV_32S, -1 where invalid (0 for the lowest)
  cv::Mat valid;                  // CV_8U 255 where every wrapped phase is finite and the mask is set
};

// wrapped: CV_32F wrapped phases of one size, any range (only phi mod 2 pi
// matters); fringe_counts: F_i, strictly decreasing, last = 1; mask: optional CV_8U.
TpuResult tpu(const std::vector<cv::Mat>& wrapped, const std::vector<double>& fringe_counts,
              const cv::Mat& mask = cv::Mat());

// Largest error e (radians) that every wrapped phase may carry with no
// fringe-order error anywhere: unwrapping step j fails once
// (F_j / F_(j-1)) e + e reaches pi, so e < pi / (max ratio + 1).
double tpu_error_bound(const std::vector<double>& fringe_counts);

}  // namespace hsure::fpp
