#include "data/rig.h"

#include <yaml-cpp/yaml.h>

#include <cmath>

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

RigConfig RigConfig::Load(const std::string& path, const std::vector<std::string>& overrides, Use use) {
  YamlMap root(load_yaml_with_overrides(path, overrides), "", path);
  RigConfig r;
  const bool render = use == Use::kRender;
  // Keys rendering needs, optional for an import.
  auto rendering = [render](YamlMap& m, const std::string& key, auto& value) {
    if (render)
      m.require(key, value);
    else
      m.get(key, value);
  };
  {
    YamlMap p = root.child("projector");
    p.require("width", r.fringes.projector_width);
    p.require("height", r.fringes.projector_height);
    rendering(p, "pitch_mm", r.sampling.projector_pitch_mm);
    p.finish();
  }
  {
    YamlMap c = root.child("camera");
    rendering(c, "width", r.sampling.camera_width);
    rendering(c, "height", r.sampling.camera_height);
    rendering(c, "pitch_mm", r.sampling.camera_pitch_mm);
    c.finish();
  }
  {
    YamlMap f = root.child("fringes");
    std::string axis = "rows";
    f.get("axis", axis);
    r.fringes.axis = fpp::parse_phase_axis(axis);
    std::string unwrapping = "hierarchical";
    f.get("unwrapping", unwrapping);
    r.fringes.unwrapping = fpp::parse_unwrapping(unwrapping);
    f.require("fringe_counts", r.fringes.fringe_counts);
    if (render || f.has("carrier_periods_px"))
      f.require("carrier_periods_px", r.fringes.carrier_periods_px);
    else
      r.fringes.carrier_periods_px.assign(r.fringes.fringe_counts.size(), 0.0);
    f.require("psp_steps", r.fringes.psp_steps);
    f.get("a", r.fringes.a);
    f.get("b", r.fringes.b);
    f.finish();
  }
  {
    YamlMap o = root.child("optics");
    o.get("mtf_cycles_per_mm", r.sampling.mtf_cycles_per_mm);
    o.get("max_phase_gradient", r.sampling.max_phase_gradient);
    o.finish();
  }
  {
    YamlMap g = root.child("geometry");
    g.get("working_distance_mm", r.geometry.working_distance_mm);
    g.get("projector_distance_mm", r.geometry.projector_distance_mm);
    g.get("triangulation_angle_deg", r.geometry.triangulation_angle_deg);
    g.finish();
  }
  {
    YamlMap m = root.child("radiometry");
    Radiometry& q = r.radiometry;
    m.get("supersample", q.supersample);
    m.get("projector_gamma", q.projector_gamma);
    m.get("projector_defocus_px", q.projector_defocus_px);
    m.get("camera_defocus_px", q.camera_defocus_px);
    m.get("background", q.background);
    m.get("ambient", q.ambient);
    m.get("exposure", q.exposure);
    m.get("full_well_e", q.full_well_e);
    m.get("read_noise_dn", q.read_noise_dn);
    m.finish();
  }
  root.finish();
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

namespace {
template <class T>
YAML::Node flow(const std::vector<T>& v) {
  YAML::Node n(v);
  n.SetStyle(YAML::EmitterStyle::Flow);
  return n;
}
}  // namespace

std::string RigConfig::ToYaml() const {
  YAML::Node n;
  n["projector"]["width"] = fringes.projector_width;
  n["projector"]["height"] = fringes.projector_height;
  n["projector"]["pitch_mm"] = sampling.projector_pitch_mm;
  n["camera"]["width"] = sampling.camera_width;
  n["camera"]["height"] = sampling.camera_height;
  n["camera"]["pitch_mm"] = sampling.camera_pitch_mm;
  n["fringes"]["axis"] = fpp::to_string(fringes.axis);
  n["fringes"]["unwrapping"] = fpp::to_string(fringes.unwrapping);
  n["fringes"]["fringe_counts"] = flow(fringes.fringe_counts);
  n["fringes"]["carrier_periods_px"] = flow(fringes.carrier_periods_px);
  n["fringes"]["psp_steps"] = flow(fringes.psp_steps);
  n["fringes"]["a"] = fringes.a;
  n["fringes"]["b"] = fringes.b;
  n["optics"]["mtf_cycles_per_mm"] = sampling.mtf_cycles_per_mm;
  n["optics"]["max_phase_gradient"] = sampling.max_phase_gradient;
  n["geometry"]["working_distance_mm"] = geometry.working_distance_mm;
  n["geometry"]["projector_distance_mm"] = geometry.projector_distance_mm;
  n["geometry"]["triangulation_angle_deg"] = geometry.triangulation_angle_deg;
  const Radiometry& q = radiometry;
  n["radiometry"]["supersample"] = q.supersample;
  n["radiometry"]["projector_gamma"] = q.projector_gamma;
  n["radiometry"]["projector_defocus_px"] = q.projector_defocus_px;
  n["radiometry"]["camera_defocus_px"] = q.camera_defocus_px;
  n["radiometry"]["background"] = q.background;
  n["radiometry"]["ambient"] = q.ambient;
  n["radiometry"]["exposure"] = q.exposure;
  n["radiometry"]["full_well_e"] = q.full_well_e;
  n["radiometry"]["read_noise_dn"] = q.read_noise_dn;
  YAML::Emitter e;
  e << n;
  return std::string(e.c_str()) + "\n";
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

}  // namespace hsure::data
