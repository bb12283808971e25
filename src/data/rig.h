#pragma once
// A rig configuration (configs/rigs/*.yaml): projector and camera sampling,
// the fringe set, and the virtual rig's geometry and radiometry used by the
// simulator. Documented in docs/configs.md.
#include <string>
#include <vector>

#include "fpp/calibration.h"
#include "fpp/design.h"
#include "fpp/pattern.h"

namespace hsure::data {

// Where the virtual devices stand. The camera looks straight down at the
// reference plane z = 0 from working_distance_mm; the projector looks at the
// origin from projector_distance_mm, tilted by triangulation_angle_deg in
// the plane of the phase axis (so the phase varies along camera rows when
// the fringe axis is rows).
struct VirtualGeometry {
  double working_distance_mm = 300.0;
  double projector_distance_mm = 300.0;
  double triangulation_angle_deg = 20.0;
  void Check() const;
};

// Image formation, docs/method.md section 3: I_c = R (P + b1) + b2 with
// P = (I_pattern / 255)^gamma blurred by the projector's defocus.
struct Radiometry {
  int supersample = 2;  // sensor pixels per output pixel (the article: 4)
  double projector_gamma = 1.0;
  double projector_defocus_px = 0.5;  // Gaussian sigma, projector pixels
  double camera_defocus_px = 0.5;     // Gaussian sigma, output camera pixels
  double background = 0.02;           // b1, fraction of the projector's full scale
  double ambient = 0.03;              // b2, fraction of the camera's full scale
  double exposure = 0.8;              // DN / 255 for albedo 1 lit at full scale, normal incidence
  double full_well_e = 8000.0;        // electrons at 255 DN: Poisson gain = full_well_e / 255
  double read_noise_dn = 0.6;         // Gaussian read noise, DN
  void Check() const;
};

struct RigConfig {
  fpp::FringeSet fringes;
  fpp::SamplingModel sampling;
  VirtualGeometry geometry;
  Radiometry radiometry;

  // What a rig file is read for. Rendering (the simulator, pattern export and
  // the design check) needs every key; importing captures needs only what
  // labels phase-shifted frames: the projector size and the fringe set's
  // counts, steps and axis. There pitch_mm, the camera section and
  // carrier_periods_px may be left out (the carriers are then stored as 0:
  // "not given", and FTP refuses such a dataset).
  enum class Use { kRender, kImport };

  void Check() const;
  // Reads the file, applies "key.path=value" overrides, rejects unknown keys.
  static RigConfig Load(const std::string& path, const std::vector<std::string>& overrides = {},
                        Use use = Use::kRender);
  // The effective configuration, in the file's schema.
  std::string ToYaml() const;
  // The virtual rig as a calibration: camera at the output resolution.
  fpp::Calibration calibration() const;
};

// The fringe set (from a rig file or a dataset) and a calibration both say
// which projector axis the phase encodes and how many periods its highest
// frequency has; heights are wrong, silently, when they disagree. Throws a
// message naming both sources.
void check_calibration_matches(const fpp::FringeSet& fringes, const std::string& fringes_source,
                               const fpp::Calibration& calib, const std::string& calib_source);

// What the simulator renders with: the rig's virtual geometry, or (a path
// given) that calibration file, lens distortion included, in the frame of
// its reference plane (fpp::in_reference_frame), checked against the rig's
// fringes and sizes.
fpp::Calibration rendering_calibration(const RigConfig& rig, const std::string& calibration_path);

}  // namespace hsure::data
