#pragma once
// Projector patterns: the hierarchical-frequency composite fringe (HFCF,
// docs/method.md section 2) and the M-step phase-shifting sequences (section 4).
//
// Conventions used throughout src/fpp:
//  - frequencies are indexed high -> low (index 0 = high), as in the article;
//  - projector pixel (x, y) = (column, row), pixel centres at integers;
//  - the phase axis is the projector axis the fringe phase encodes: rows
//    (phase varies with y, the article's choice) or cols (with x);
//  - fringe_counts are the periods over the whole phase axis (e.g. 64, 8, 1),
//    so phi_i(y) = 2 pi F_i y / L with L the projector's length on that axis;
//    they need not be integers (a heterodyne set of 42, 45 and 48 px periods
//    on a 1920 px axis has 45.71, 42.67 and 40).
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace hsure::fpp {

enum class PhaseAxis { Rows, Cols };
PhaseAxis parse_phase_axis(const std::string& s);  // "rows" | "cols"
std::string to_string(PhaseAxis axis);

// How the absolute phase is recovered from the wrapped phases (docs/method.md
// section 5 and docs/calibration.md):
//  - hierarchical, the article's: the lowest frequency has one period over
//    the field, and each higher one is unwrapped with the one below it;
//  - heterodyne (multi-wavelength): close fringe counts F_1 > F_2 > ... whose
//    successive beats, phi_1 - phi_2, then (phi_1 - phi_2) - (phi_2 - phi_3),
//    ..., have fewer and fewer periods, the last at most one over the field
//    (periods of 42, 45 and 48 px on a 1920 px axis: beats of 630 and 5040 px).
enum class Unwrapping { Hierarchical, Heterodyne };
Unwrapping parse_unwrapping(const std::string& s);  // "hierarchical" | "heterodyne"
std::string to_string(Unwrapping unwrapping);

// The phases that temporal unwrapping climbs, from the finest (phi_1 itself)
// to the coarsest, each a signed sum of the wrapped phases (weights[m][i]
// multiplies phi_i) with counts[m] = sum_i weights[m][i] F_i periods over
// the field. Hierarchical: the frequencies themselves. Heterodyne: the m-th
// successive difference, weights (-1)^i binomial(m, i).
struct UnwrapChain {
  std::vector<std::vector<double>> weights;
  std::vector<double> counts;
};

struct FringeSet {
  int projector_width = 912;
  int projector_height = 1140;
  PhaseAxis axis = PhaseAxis::Rows;
  Unwrapping unwrapping = Unwrapping::Hierarchical;
  // high -> low; hierarchical: the last must be 1; heterodyne: the last beat at most 1
  std::vector<double> fringe_counts = {64, 8, 1};
  std::vector<double> carrier_periods_px = {4.0, 6.0, 9.0};  // projector px, high -> low carrier
  std::vector<int> psp_steps = {9, 6, 6};
  double a = 0.5;  // offset of each modulated fringe
  double b = 0.5;  // amplitude of each modulated fringe

  // Throws hsure::Error naming the offending value.
  void Check() const;
  // Check() without the carriers: what phase shifting, unwrapping and the
  // labels of captured frames need (the composite's carriers matter only to
  // render it and to FTP).
  void CheckPhaseShifting() const;
  std::size_t num_frequencies() const { return fringe_counts.size(); }
  int phase_length() const { return axis == PhaseAxis::Rows ? projector_height : projector_width; }
  int carrier_length() const { return axis == PhaseAxis::Rows ? projector_width : projector_height; }
  // Absolute phase of frequency i at projector coordinate c along the phase axis.
  double phase_at(std::size_t i, double c) const;
  UnwrapChain unwrap_chain() const;
  static std::string frequency_name(std::size_t i, std::size_t count);  // "high", "mid", "low", "f3".
};

// The HFCF as a continuous function of projector coordinates, normalised with
// the min/max of the discrete projector image so that at() and render() agree
// on every projector pixel.
class Hfcf {
 public:
  explicit Hfcf(const FringeSet& set);
  // Intensity in [0, 255] (before 8-bit rounding) at projector (x, y).
  double at(double x, double y) const;
  // Intensity of term i alone, on the same scale and without the offset that
  // normalisation adds: at() = offset() + sum_i term(i, x, y).
  double term(std::size_t i, double x, double y) const;
  double offset() const { return offset_; }
  // Projector image, CV_32F, projector_height x projector_width, values in [0, 255].
  cv::Mat render() const;
  const FringeSet& set() const { return set_; }

 private:
  double unscaled_term(std::size_t i, double x, double y) const;
  double raw(double x, double y) const;
  FringeSet set_;
  double scale_ = 1.0, offset_ = 0.0;
};

// Intensity in [0, 255] of PSP frame m of frequency i at projector (x, y):
// 255 (a + b cos(phi_i - 2 pi m / M_i)).
double psp_value(const FringeSet& set, std::size_t i, int m, double x, double y);
// The M_i frames of frequency i at projector resolution, CV_32F in [0, 255].
std::vector<cv::Mat> render_psp(const FringeSet& set, std::size_t i);

}  // namespace hsure::fpp
