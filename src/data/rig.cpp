#include "data/rig.h"

#include <yaml-cpp/yaml.h>

#include "util/config.h"

namespace hsure::data {

void RigConfig::Check() const {
  fringes.Check();
  sampling.Check();
}

RigConfig RigConfig::Load(const std::string& path, const std::vector<std::string>& overrides) {
  YamlMap root(load_yaml_with_overrides(path, overrides), "");
  RigConfig r;
  {
    YamlMap p = root.child("projector");
    p.require("width", r.fringes.projector_width);
    p.require("height", r.fringes.projector_height);
    p.require("pitch_mm", r.sampling.projector_pitch_mm);
    p.finish();
  }
  {
    YamlMap c = root.child("camera");
    c.require("width", r.sampling.camera_width);
    c.require("height", r.sampling.camera_height);
    c.require("pitch_mm", r.sampling.camera_pitch_mm);
    c.finish();
  }
  {
    YamlMap f = root.child("fringes");
    std::string axis = "rows";
    f.get("axis", axis);
    r.fringes.axis = fpp::parse_phase_axis(axis);
    f.require("fringe_counts", r.fringes.fringe_counts);
    f.require("carrier_periods_px", r.fringes.carrier_periods_px);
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
  root.finish();
  try {
    r.Check();
  } catch (const Error& e) {
    throw Error("rig '" + path + "': " + e.what());
  }
  return r;
}

std::string RigConfig::ToYaml() const {
  YAML::Emitter e;
  e << YAML::BeginMap;
  e << YAML::Key << "projector" << YAML::Value << YAML::BeginMap << YAML::Key << "width" << YAML::Value
    << fringes.projector_width << YAML::Key << "height" << YAML::Value << fringes.projector_height << YAML::Key
    << "pitch_mm" << YAML::Value << sampling.projector_pitch_mm << YAML::EndMap;
  e << YAML::Key << "camera" << YAML::Value << YAML::BeginMap << YAML::Key << "width" << YAML::Value
    << sampling.camera_width << YAML::Key << "height" << YAML::Value << sampling.camera_height << YAML::Key
    << "pitch_mm" << YAML::Value << sampling.camera_pitch_mm << YAML::EndMap;
  e << YAML::Key << "fringes" << YAML::Value << YAML::BeginMap;
  e << YAML::Key << "axis" << YAML::Value << fpp::to_string(fringes.axis);
  e << YAML::Key << "fringe_counts" << YAML::Value << YAML::Flow << fringes.fringe_counts;
  e << YAML::Key << "carrier_periods_px" << YAML::Value << YAML::Flow << fringes.carrier_periods_px;
  e << YAML::Key << "psp_steps" << YAML::Value << YAML::Flow << fringes.psp_steps;
  e << YAML::Key << "a" << YAML::Value << fringes.a << YAML::Key << "b" << YAML::Value << fringes.b;
  e << YAML::EndMap;
  e << YAML::Key << "optics" << YAML::Value << YAML::BeginMap << YAML::Key << "mtf_cycles_per_mm" << YAML::Value
    << sampling.mtf_cycles_per_mm << YAML::Key << "max_phase_gradient" << YAML::Value << sampling.max_phase_gradient
    << YAML::EndMap;
  e << YAML::EndMap;
  return std::string(e.c_str()) + "\n";
}

}  // namespace hsure::data
