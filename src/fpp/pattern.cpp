#include "fpp/pattern.h"

#include <cmath>
#include <limits>

#include "util/error.h"

namespace hsure::fpp {

PhaseAxis parse_phase_axis(const std::string& s) {
  if (s == "rows") return PhaseAxis::Rows;
  if (s == "cols") return PhaseAxis::Cols;
  throw Error("phase axis '" + s + "' is not one of: rows, cols");
}

std::string to_string(PhaseAxis axis) { return axis == PhaseAxis::Rows ? "rows" : "cols"; }

Unwrapping parse_unwrapping(const std::string& s) {
  if (s == "hierarchical") return Unwrapping::Hierarchical;
  if (s == "heterodyne") return Unwrapping::Heterodyne;
  throw Error("unwrapping '" + s + "' is not one of: hierarchical, heterodyne");
}

std::string to_string(Unwrapping unwrapping) {
  return unwrapping == Unwrapping::Hierarchical ? "hierarchical" : "heterodyne";
}

UnwrapChain FringeSet::unwrap_chain() const {
  const std::size_t n = fringe_counts.size();
  UnwrapChain c;
  for (std::size_t m = 0; m < n; ++m) {
    std::vector<double> w(n, 0.0);
    if (unwrapping == Unwrapping::Hierarchical) {
      w[m] = 1;
    } else {
      double binomial = 1;  // binomial(m, i), built up term by term
      for (std::size_t i = 0; i <= m; ++i) {
        w[i] = (i % 2 ? -1.0 : 1.0) * binomial;
        binomial = binomial * static_cast<double>(m - i) / static_cast<double>(i + 1);
      }
    }
    double count = 0;
    for (std::size_t i = 0; i < n; ++i) count += w[i] * fringe_counts[i];
    c.weights.push_back(w);
    c.counts.push_back(count);
  }
  return c;
}

std::string FringeSet::frequency_name(std::size_t i, std::size_t count) {
  if (count == 3) return i == 0 ? "high" : i == 1 ? "mid" : "low";
  return "f" + std::to_string(i + 1);
}

void FringeSet::Check() const {
  CheckPhaseShifting();
  check(carrier_periods_px.size() == fringe_counts.size(),
        "carrier_periods_px has " + std::to_string(carrier_periods_px.size()) + " entries but fringe_counts has " +
            std::to_string(fringe_counts.size()) + ": give one carrier per frequency");
  for (std::size_t i = 0; i < carrier_periods_px.size(); ++i) {
    check(std::isfinite(carrier_periods_px[i]) && carrier_periods_px[i] > 0,
          "carrier_periods_px must be positive (a dataset imported without the composite's carriers cannot be "
          "rendered or measured by FTP: add fringes.carrier_periods_px to the rig and import again)");
    check(i == 0 || carrier_periods_px[i] > carrier_periods_px[i - 1],
          "carrier periods must grow from the high to the low frequency (f_car,1 > f_car,2 > ...)");
  }
}

void FringeSet::CheckPhaseShifting() const {
  // Beyond these a pattern or a PSP sequence does not fit in memory, or
  // describes no projector made: refused before anything is allocated.
  constexpr int kMaxProjectorPx = 16384, kMaxSteps = 64;
  check(projector_width > 0 && projector_height > 0 && projector_width <= kMaxProjectorPx &&
            projector_height <= kMaxProjectorPx,
        "projector size " + std::to_string(projector_width) + "x" + std::to_string(projector_height) +
            " must be positive and at most " + std::to_string(kMaxProjectorPx) + " px per side");
  check(!fringe_counts.empty(), "fringe_counts is empty: give at least one frequency (e.g. [64, 8, 1])");
  check(psp_steps.size() == fringe_counts.size(), "psp_steps has " + std::to_string(psp_steps.size()) +
                                                      " entries but fringe_counts has " +
                                                      std::to_string(fringe_counts.size()));
  for (std::size_t i = 0; i < fringe_counts.size(); ++i) {
    check(std::isfinite(fringe_counts[i]) && fringe_counts[i] > 0, "fringe_counts must be positive");
    check(psp_steps[i] >= 3 && psp_steps[i] <= kMaxSteps,
          "psp_steps[" + std::to_string(i) + "] = " + std::to_string(psp_steps[i]) +
              ": phase shifting needs at least 3 steps, and this tool accepts at most " + std::to_string(kMaxSteps));
    if (i > 0) {
      check(fringe_counts[i] < fringe_counts[i - 1], "fringe_counts must decrease from high to low frequency (got " +
                                                         std::to_string(fringe_counts[i - 1]) + " then " +
                                                         std::to_string(fringe_counts[i]) + ")");
    }
  }
  if (unwrapping == Unwrapping::Hierarchical) {
    check(fringe_counts.back() == 1.0,
          "the lowest frequency must have exactly one period over the phase axis (fringe_counts last = 1, got " +
              std::to_string(fringe_counts.back()) +
              ") so that it is absolute without unwrapping; a set of close periods unwrapped by their beats "
              "is fringes.unwrapping: heterodyne");
  } else {
    check(fringe_counts.size() >= 2, "heterodyne unwrapping needs at least two frequencies");
    const std::vector<double> beats = unwrap_chain().counts;
    std::string listed;
    for (double b : beats) listed += (listed.empty() ? "" : ", ") + std::to_string(b);
    for (std::size_t m = 1; m < beats.size(); ++m)
      check(beats[m] > 0 && beats[m] < beats[m - 1],
            "heterodyne fringe_counts give beats of " + listed +
                " periods over the phase axis: each beat must have fewer periods than the one before it and more "
                "than 0; choose periods closer together and evenly spaced (e.g. 42, 45, 48 px)");
    check(beats.back() <= 1.0 + 1e-9, "heterodyne fringe_counts give beats of " + listed +
                                          " periods over the phase axis: the last must be at most 1 so that it "
                                          "is absolute; choose periods closer together");
  }
  check(a >= b && b > 0 && a + b <= 1.0 + 1e-12,
        "fringe offset a and amplitude b must satisfy 0 < b <= a and a + b <= 1");
}

double FringeSet::phase_at(std::size_t i, double c) const { return 2.0 * M_PI * fringe_counts[i] * c / phase_length(); }

Hfcf::Hfcf(const FringeSet& set) : set_(set) {
  set_.Check();
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (int y = 0; y < set_.projector_height; ++y)
    for (int x = 0; x < set_.projector_width; ++x) {
      const double v = raw(x, y);
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  check(hi > lo, "the HFCF is constant for this fringe set: check the carriers and counts");
  scale_ = 255.0 / (hi - lo);
  offset_ = -lo * scale_;
}

double Hfcf::unscaled_term(std::size_t i, double x, double y) const {
  const bool rows = set_.axis == PhaseAxis::Rows;
  const double c_phase = rows ? y : x, c_carrier = rows ? x : y;
  return (set_.a + set_.b * std::cos(set_.phase_at(i, c_phase))) *
         std::cos(2.0 * M_PI * c_carrier / set_.carrier_periods_px[i]);
}

double Hfcf::term(std::size_t i, double x, double y) const { return scale_ * unscaled_term(i, x, y); }

double Hfcf::raw(double x, double y) const {
  double s = 0.0;
  for (std::size_t i = 0; i < set_.num_frequencies(); ++i) s += unscaled_term(i, x, y);
  return s;
}

double Hfcf::at(double x, double y) const {
  double s = offset_;
  for (std::size_t i = 0; i < set_.num_frequencies(); ++i) s += term(i, x, y);
  return s;
}

cv::Mat Hfcf::render() const {
  cv::Mat img(set_.projector_height, set_.projector_width, CV_32F);
  img.forEach<float>([&](float& v, const int* p) { v = static_cast<float>(at(p[1], p[0])); });
  return img;
}

double psp_value(const FringeSet& set, std::size_t i, int m, double x, double y) {
  const double c = set.axis == PhaseAxis::Rows ? y : x;
  const double delta = 2.0 * M_PI * m / set.psp_steps[i];
  return 255.0 * (set.a + set.b * std::cos(set.phase_at(i, c) - delta));
}

std::vector<cv::Mat> render_psp(const FringeSet& set, std::size_t i) {
  set.Check();
  check(i < set.num_frequencies(), "frequency index out of range");
  std::vector<cv::Mat> frames;
  for (int m = 0; m < set.psp_steps[i]; ++m) {
    cv::Mat img(set.projector_height, set.projector_width, CV_32F);
    img.forEach<float>([&](float& v, const int* p) { v = static_cast<float>(psp_value(set, i, m, p[1], p[0])); });
    frames.push_back(img);
  }
  return frames;
}

}  // namespace hsure::fpp
