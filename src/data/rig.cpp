#include "data/rig.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <type_traits>

#include "util/config.h"

namespace hsure::data {

void VirtualGeometry::Check() const {
  check(working_distance_mm > 0 && projector_distance_mm > 0, "geometry distances must be positive");
  check(triangulation_angle_deg > 1 && triangulation_angle_deg < 80,
        "geometry.triangulation_angle_deg must be between 1 and 80 degrees");
}

void Radiometry::Check() const {
  check(supersample >= 1 && supersample <= 8, "radiometry.supersample must be 1..8");
  check(projector_gamma > 0, "radiometry.projector_gamma must be positive");
  check(projector_defocus_px >= 0 && camera_defocus_px >= 0, "defocus sigmas must be >= 0");
  check(background >= 0 && ambient >= 0 && exposure > 0, "background, ambient must be >= 0 and exposure > 0");
  check(full_well_e > 0 && read_noise_dn >= 0, "full_well_e must be > 0 and read_noise_dn >= 0");
  for (double v : {projector_gamma, projector_defocus_px, camera_defocus_px, background, ambient, exposure, full_well_e,
                   read_noise_dn})
    check(std::isfinite(v), "radiometry: every value must be a finite number (one is " + std::to_string(v) + ")");
}

void RigConfig::Check() const {
  fringes.Check();
  sampling.Check();
  geometry.Check();
  radiometry.Check();
}

namespace {

// Whether a rig key must be present: always, only where the rig renders
// (an import needs only what labelling phase-shifted frames needs), or
// never (it has a default).
enum class Need { kAlways, kRender, kOptional };

// Every key of a rig file, once: f(section, key, field, need) in the order
// of the file. The reader and the writer both walk it; tests/test_simulator.cpp
// checks the docs table against the writer's keys.
template <class Rig, class F>
void for_each_field(Rig& r, F&& f) {
  f("projector", "width", r.fringes.projector_width, Need::kAlways);
  f("projector", "height", r.fringes.projector_height, Need::kAlways);
  f("projector", "pitch_mm", r.sampling.projector_pitch_mm, Need::kRender);
  f("camera", "width", r.sampling.camera_width, Need::kRender);
  f("camera", "height", r.sampling.camera_height, Need::kRender);
  f("camera", "pitch_mm", r.sampling.camera_pitch_mm, Need::kRender);
  f("fringes", "axis", r.fringes.axis, Need::kOptional);
  f("fringes", "unwrapping", r.fringes.unwrapping, Need::kOptional);
  f("fringes", "fringe_counts", r.fringes.fringe_counts, Need::kAlways);
  f("fringes", "carrier_periods_px", r.fringes.carrier_periods_px, Need::kRender);
  f("fringes", "psp_steps", r.fringes.psp_steps, Need::kAlways);
  f("fringes", "a", r.fringes.a, Need::kOptional);
  f("fringes", "b", r.fringes.b, Need::kOptional);
  f("optics", "mtf_cycles_per_mm", r.sampling.mtf_cycles_per_mm, Need::kOptional);
  f("optics", "max_phase_gradient", r.sampling.max_phase_gradient, Need::kOptional);
  f("geometry", "working_distance_mm", r.geometry.working_distance_mm, Need::kOptional);
  f("geometry", "projector_distance_mm", r.geometry.projector_distance_mm, Need::kOptional);
  f("geometry", "triangulation_angle_deg", r.geometry.triangulation_angle_deg, Need::kOptional);
  f("radiometry", "supersample", r.radiometry.supersample, Need::kOptional);
  f("radiometry", "projector_gamma", r.radiometry.projector_gamma, Need::kOptional);
  f("radiometry", "projector_defocus_px", r.radiometry.projector_defocus_px, Need::kOptional);
  f("radiometry", "camera_defocus_px", r.radiometry.camera_defocus_px, Need::kOptional);
  f("radiometry", "background", r.radiometry.background, Need::kOptional);
  f("radiometry", "ambient", r.radiometry.ambient, Need::kOptional);
  f("radiometry", "exposure", r.radiometry.exposure, Need::kOptional);
  f("radiometry", "full_well_e", r.radiometry.full_well_e, Need::kOptional);
  f("radiometry", "read_noise_dn", r.radiometry.read_noise_dn, Need::kOptional);
}

// The phase axis and the unwrapping scheme are written by name.
template <class T>
constexpr bool is_named_v = std::is_same_v<T, fpp::PhaseAxis> || std::is_same_v<T, fpp::Unwrapping>;
fpp::PhaseAxis parse_named(const std::string& s, fpp::PhaseAxis) { return fpp::parse_phase_axis(s); }
fpp::Unwrapping parse_named(const std::string& s, fpp::Unwrapping) { return fpp::parse_unwrapping(s); }

}  // namespace

RigConfig RigConfig::Load(const std::string& path, const std::vector<std::string>& overrides, Use use) {
  YamlMap root(load_yaml_with_overrides(path, overrides), "", path);
  RigConfig r;
  const bool render = use == Use::kRender;
  bool carriers = false;  // carrier_periods_px given
  YamlSections sections(root);
  for_each_field(r, [&](const char* section, const char* key, auto& field, Need need) {
    using T = std::decay_t<decltype(field)>;
    YamlMap& m = sections[section];
    if (std::string(key) == "carrier_periods_px") carriers = m.has(key);
    if constexpr (is_named_v<T>) {
      std::string name = fpp::to_string(field);
      m.get(key, name);
      field = parse_named(name, field);
    } else if (need == Need::kAlways || (need == Need::kRender && render)) {
      m.require(key, field);
    } else {
      m.get(key, field);
    }
  });
  // An import's rig may leave the carriers out: stored as 0 (no FTP).
  if (!carriers) r.fringes.carrier_periods_px.assign(r.fringes.fringe_counts.size(), 0.0);
  sections.finish();
  try {
    if (render)
      r.Check();
    else
      r.fringes.CheckPhaseShifting();
  } catch (const Error& e) {
    throw Error("rig '" + path + "': " + e.what());
  }
  return r;
}

std::string RigConfig::ToYaml() const {
  YAML::Node n;
  for_each_field(*this, [&](const char* section, const char* key, const auto& field, Need) {
    using T = std::decay_t<decltype(field)>;
    if constexpr (is_named_v<T>)
      n[section][key] = fpp::to_string(field);
    else
      n[section][key] = flow_style(YAML::Node(field));
  });
  return yaml_text(n);
}

fpp::Calibration RigConfig::calibration() const {
  Check();
  fpp::Calibration c;
  const double wd = geometry.working_distance_mm, pd = geometry.projector_distance_mm;
  const double th = geometry.triangulation_angle_deg * M_PI / 180.0;
  const bool rows = fringes.axis == fpp::PhaseAxis::Rows;
  c.camera.size = {sampling.camera_width, sampling.camera_height};
  const double fc = wd / sampling.camera_pitch_mm;
  c.camera.K = cv::Matx33d(fc, 0, 0.5 * (c.camera.size.width - 1), 0, fc, 0.5 * (c.camera.size.height - 1), 0, 0, 1);
  // Camera x = world x, camera y = -world y, looking down -z.
  c.camera.R = cv::Matx33d(1, 0, 0, 0, -1, 0, 0, 0, -1);
  c.camera.t = -(c.camera.R * cv::Vec3d(0, 0, wd));
  // The baseline lies along the world axis the phase varies along in the camera.
  const cv::Vec3d eye =
      rows ? cv::Vec3d(0, -pd * std::sin(th), pd * std::cos(th)) : cv::Vec3d(pd * std::sin(th), 0, pd * std::cos(th));
  c.projector.size = {fringes.projector_width, fringes.projector_height};
  const double fp = pd / sampling.projector_pitch_mm;
  c.projector.K =
      cv::Matx33d(fp, 0, 0.5 * (c.projector.size.width - 1), 0, fp, 0.5 * (c.projector.size.height - 1), 0, 0, 1);
  c.projector.R = fpp::look_at(eye, {0, 0, 0}, cv::Vec3d(1, 0, 0));
  c.projector.t = -(c.projector.R * eye);
  c.axis = fringes.axis;
  c.fringe_count = fringes.fringe_counts.front();
  c.Check();
  return c;
}

void check_calibration_matches(const fpp::FringeSet& fringes, const std::string& fringes_source,
                               const fpp::Calibration& calib, const std::string& calib_source) {
  check(!fringes.fringe_counts.empty(), "'" + fringes_source + "' lists no fringe frequencies");
  check(calib.axis == fringes.axis, "'" + calib_source + "' says the phase encodes projector " +
                                        fpp::to_string(calib.axis) + " but '" + fringes_source + "' says " +
                                        fpp::to_string(fringes.axis) + ": make phase_axis agree in both files");
  check(std::abs(calib.fringe_count - fringes.fringe_counts[0]) < 1e-9,
        "'" + calib_source + "' has fringe_count " + std::to_string(calib.fringe_count) +
            " but the highest frequency of '" + fringes_source + "' has " + std::to_string(fringes.fringe_counts[0]) +
            " periods: make them agree (the calibration's fringe_count is the rig's first fringe count)");
}

fpp::Calibration rendering_calibration(const RigConfig& rig, const std::string& calibration_path) {
  if (calibration_path.empty()) return rig.calibration();
  fpp::Calibration calib = fpp::in_reference_frame(fpp::load_calibration(calibration_path));
  check_calibration_matches(rig.fringes, "the rig file", calib, calibration_path);
  check(calib.camera.size == cv::Size(rig.sampling.camera_width, rig.sampling.camera_height) &&
            calib.projector.size == cv::Size(rig.fringes.projector_width, rig.fringes.projector_height),
        "calibration '" + calibration_path + "' is of a " + std::to_string(calib.camera.size.width) + "x" +
            std::to_string(calib.camera.size.height) + " camera and a " + std::to_string(calib.projector.size.width) +
            "x" + std::to_string(calib.projector.size.height) + " projector, but the rig file's are " +
            std::to_string(rig.sampling.camera_width) + "x" + std::to_string(rig.sampling.camera_height) + " and " +
            std::to_string(rig.fringes.projector_width) + "x" + std::to_string(rig.fringes.projector_height));
  return calib;
}

}  // namespace hsure::data
