#pragma once
// Temporal phase unwrapping (docs/method.md section 5, with its index fix).
// Inputs are ordered high -> low frequency like everything in src/fpp.
//
// tpu() climbs a chain of phases psi_m with C_m periods over the field,
// C_0 > C_1 > ... > C_last, the last at most one period (so it is absolute
// as it is, psi_last mod 2 pi, or that minus 2 pi in the upper half of the
// unused range (2 pi C_last, 2 pi) when C_last < 1): for each finer phase
//   k_m = round(((C_m / C_(m+1)) Psi_(m+1) - psi_m) / (2 pi)),  Psi_m = psi_m + 2 pi k_m.
// unwrap() builds that chain from a fringe set (FringeSet::unwrap_chain):
// the frequencies themselves for the hierarchical scheme; phi_1 and the
// successive beat phases for the heterodyne scheme, whose other frequencies
// then take their orders from the highest's absolute phase,
//   k_i = round(((F_i / F_1) Phi_1 - phi_i) / (2 pi)).
#include <opencv2/core.hpp>
#include <vector>

#include "fpp/pattern.h"

namespace hsure::fpp {

struct TpuResult {
  std::vector<cv::Mat> absolute;  // Phi_i, CV_32F, NaN where invalid; high -> low
  std::vector<cv::Mat> order;     // k_i, CV_32S, -1 where invalid (0 for the last of a hierarchical chain)
  cv::Mat valid;                  // CV_8U 255 where every wrapped phase is finite and the mask is set
};

// wrapped: CV_32F wrapped phases of one size, any range (only phi mod 2 pi
// matters); counts: C_m, strictly decreasing, 0 < last <= 1; mask: optional CV_8U.
TpuResult tpu(const std::vector<cv::Mat>& wrapped, const std::vector<double>& counts, const cv::Mat& mask = cv::Mat());

// The absolute phase of every frequency of the set, by its unwrapping scheme.
TpuResult unwrap(const FringeSet& set, const std::vector<cv::Mat>& wrapped, const cv::Mat& mask = cv::Mat());

// Largest error e (radians) that every wrapped phase may carry with no
// fringe-order error anywhere. Chain phase m carries up to
// e sum_i |weights[m][i]| (beats add their phases' errors), and step m fails
// once (C_m / C_(m+1)) |e_(m+1)| + |e_m| reaches pi. Hierarchical 64/8/1:
// pi / 9; heterodyne 42/45/48 px: pi / 34.
double unwrap_error_bound(const FringeSet& set);

// Probability of a fringe-order error of the highest frequency's absolute
// phase, from independent Gaussian errors of variance s2_phi[i] (CV_32F) on
// the wrapped phases: 1 - prod_m (1 - P(|a_m . e| > pi)), where the error of
// step m is a_m . e = (C_m / C_(m+1)) (weights[m+1] . e) - weights[m] . e.
// The product treats the steps as independent; heterodyne steps share
// phases, and a Monte Carlo of 42/45/48 px sets gives 0.83-0.89 times this
// (tests/test_tpu.cpp): a slight over-estimate.
cv::Mat order_error_probability(const std::vector<cv::Mat>& s2_phi, const FringeSet& set);

}  // namespace hsure::fpp
