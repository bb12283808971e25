#include "data/manifest.h"

#include <yaml-cpp/yaml.h>

#include <filesystem>

#include "util/config.h"
#include "util/error.h"

namespace fs = std::filesystem;

namespace hsure::data {

CaptureManifest CaptureManifest::Load(const std::string& path) {
  CaptureManifest m;
  m.source = path;
  YamlMap root(load_yaml(path), "", path);
  root.require("calibration", m.calibration);
  root.require("rig", m.rig);
  root.get("full_scale", m.labels.full_scale);
  root.get("amplitude_threshold", m.labels.amplitude_threshold);
  std::vector<double> heights = {m.labels.min_height_mm, m.labels.max_height_mm};
  root.get("valid_height_mm", heights);
  check(heights.size() == 2, "import: valid_height_mm must be [min, max]");
  m.labels.min_height_mm = heights[0];
  m.labels.max_height_mm = heights[1];
  m.labels.Check("import: " + path);
  {
    YamlMap p = root.child("preprocess");
    if (p.has("crop")) {
      try {
        p.require("crop", m.crop);
      } catch (const Error&) {
        p.require("crop", m.crop_rect);
        check(m.crop_rect.size() == 4, "import: preprocess.crop must be centre, none or [x, y, width, height]");
        m.crop = "rect";
      }
    }
    p.get("output", m.output);
    p.finish();
  }
  check(m.crop == "centre" || m.crop == "none" || m.crop == "rect",
        "import: preprocess.crop must be centre, none or [x, y, w, h]");
  check(m.output.empty() || m.output.size() == 2, "import: preprocess.output must be [width, height]");
  check(root.has("scenes"), "import: the manifest lists no scenes");
  YAML::Node scenes;
  root.get("scenes", scenes);
  root.finish();
  check(scenes.IsSequence() && scenes.size() > 0, "import: 'scenes' must be a non-empty list");
  for (std::size_t k = 0; k < scenes.size(); ++k) {
    YamlMap s(scenes[k], "scenes[" + std::to_string(k) + "]", path);
    CaptureScene e;
    e.name = "scene_" + std::to_string(k);
    s.get("name", e.name);
    s.require("hfcf", e.hfcf);
    check(s.has_child("psp"), "import: scene '" + e.name + "' lists no PSP frames (psp: {high: {frames: [...]}, ...})");
    YAML::Node psp;
    s.get("psp", psp);
    s.finish();
    for (const auto& kv : psp) {
      PspFrames f;
      f.frequency = kv.first.as<std::string>();
      YamlMap fm(kv.second, "scenes[" + std::to_string(k) + "].psp." + f.frequency, path);
      fm.require("frames", f.frames);
      fm.get("shift_sign", f.shift_sign);
      fm.finish();
      check(f.shift_sign == 1 || f.shift_sign == -1, "import: shift_sign must be 1 or -1 (scene '" + e.name + "')");
      e.psp.push_back(f);
    }
    m.scenes.push_back(e);
  }
  return m;
}

std::string CaptureManifest::ToYaml() const {
  YAML::Node n;
  n["calibration"] = calibration;
  n["rig"] = rig;
  n["preprocess"]["crop"] = crop == "rect" ? flow_style(YAML::Node(crop_rect)) : YAML::Node(crop);
  if (!output.empty()) n["preprocess"]["output"] = flow_style(YAML::Node(output));
  n["full_scale"] = labels.full_scale;
  n["amplitude_threshold"] = labels.amplitude_threshold;
  n["valid_height_mm"] = flow_style(YAML::Node(std::vector<double>{labels.min_height_mm, labels.max_height_mm}));
  for (const auto& s : scenes) {
    YAML::Node e;
    e["name"] = s.name;
    e["hfcf"] = s.hfcf;
    for (const auto& f : s.psp) {
      e["psp"][f.frequency]["frames"] = f.frames;
      e["psp"][f.frequency]["shift_sign"] = f.shift_sign;
    }
    n["scenes"].push_back(e);
  }
  return yaml_text(n);
}

std::string CaptureManifest::resolve(const std::string& path) const {
  return fs::path(path).is_absolute() ? path : (fs::path(source).parent_path() / path).string();
}

std::vector<std::string> CaptureManifest::psp_frames(const CaptureScene& scene, const std::string& frequency) const {
  for (const auto& f : scene.psp) {
    if (f.frequency != frequency) continue;
    // Frames shot with shifts -2 pi m / M are the +2 pi m / M sequence in the order 0, M-1, ..., 1.
    const std::size_t count = f.frames.size();
    std::vector<std::string> ordered(count);
    for (std::size_t m = 0; m < count; ++m) ordered[m] = resolve(f.frames[f.shift_sign > 0 ? m : (count - m) % count]);
    return ordered;
  }
  throw Error("import: scene '" + scene.name + "' has no PSP frames for the " + frequency + " frequency");
}

}  // namespace hsure::data
