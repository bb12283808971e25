#pragma once
// Frequency-design check for an HFCF (docs/method.md section 2).
//
// Two kinds of figure are reported:
//  - the article's bound p_min on the finest usable fringe period, in
//    projector pixels, and the finest period of the set in camera pixels;
//  - the spectrum of the pattern as the camera samples it: the pattern is
//    evaluated on a 4x supersampled grid at the camera's pitch, area-averaged
//    to camera pixels (so frequencies above Nyquist alias as they would on a
//    sensor), Hann-windowed and Fourier transformed.
// Each frequency i forms one lobe group: a carrier lobe at (f_car,i, 0) and
// two modulation lobes at (f_car,i, +-f_mod,i) (and their mirror images).
// Groups must not overlap: the analytic distance between lobes of different
// groups (or the DC lobe), after aliasing into the camera band, must be at
// least kMinLobeGapBins FFT bins (two Hann main-lobe half-widths), and the
// measured crosstalk (energy of everything else inside a group's band,
// relative to the group's own energy) must stay below kMaxCrosstalkDb.
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "fpp/pattern.h"

namespace hsure::fpp {

// How the camera samples the projected pattern on the object (reference plane).
struct SamplingModel {
  double camera_pitch_mm = 0.025;     // camera pixel footprint on the object
  double projector_pitch_mm = 0.025;  // projector pixel footprint on the object
  int camera_width = 912;             // camera field analysed, pixels
  int camera_height = 912;
  double mtf_cycles_per_mm = 0.0;   // f_MTF; 0 leaves the MTF term out of p_min
  double max_phase_gradient = 0.0;  // the article's |grad phi|_max; 0 leaves its term out
  void Check() const;
  // Projector pixels covered by one camera pixel.
  double projector_px_per_camera_px() const { return camera_pitch_mm / projector_pitch_mm; }
};

constexpr double kMinCameraPeriodPx = 3.0;
constexpr double kMinLobeGapBins = 4.0;
constexpr double kMaxCrosstalkDb = -20.0;

struct LobeGroupReport {
  std::string name;                  // high, mid, low
  double carrier_cycles_per_px = 0;  // camera sampling, after aliasing into (-0.5, 0.5]
  double modulation_cycles_per_px = 0;
  double finest_period_camera_px = 0;   // 1 / |(f_car, f_mod)|
  double gap_to_other_groups_bins = 0;  // smallest lobe distance to another group or DC
  double sideband_offset_bins = 0;      // f_mod in bins: FTP can isolate the sidebands when >= kMinLobeGapBins
  double crosstalk_db = 0;              // measured
};

struct DesignReport {
  double p_min_projector_px = 0;
  // Terms of p_min, in projector pixels; unset where the input was not given.
  double p_term_projector_nyquist = 2.0;
  double p_term_camera_nyquist = 0;
  std::optional<double> p_term_mtf;
  std::optional<double> p_term_phase_gradient;
  double finest_modulation_period_projector_px = 0;
  double finest_carrier_period_projector_px = 0;
  double finest_period_camera_px = 0;
  // Temporal unwrapping: the scheme, the fringe counts of the phases it
  // climbs and the largest error per wrapped phase that can never cause an
  // order error (unwrap_error_bound, src/fpp/tpu.h).
  Unwrapping unwrapping = Unwrapping::Hierarchical;
  std::vector<double> unwrap_chain_counts;
  double unwrap_error_bound_rad = 0;
  std::vector<LobeGroupReport> groups;
  std::vector<std::string> failures;  // one line per failed bound, with the amount
  cv::Mat spectrum;                   // CV_32F log10(1 + |F|), DC centred, camera field size

  bool ok() const { return failures.empty(); }
  nlohmann::json to_json() const;
};

DesignReport analyse_design(const FringeSet& set, const SamplingModel& sampling);

// Throws hsure::Error listing every failed bound when the report is not ok.
void require_valid_design(const DesignReport& report);

}  // namespace hsure::fpp
