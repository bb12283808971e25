#include "data/import.h"

#include <yaml-cpp/yaml.h>
#include <nlohmann/json.hpp>

#include <filesystem>

#include "data/dataset.h"
#include "data/labels.h"
#include "data/rig.h"
#include "fpp/image_io.h"
#include "util/atomic_file.h"
#include "util/config.h"
#include "util/error.h"
#include "util/progress.h"

namespace fs = std::filesystem;

namespace hsure::data {

namespace {

struct SceneEntry {
  std::string name, hfcf;
  std::vector<std::vector<std::string>> psp;  // [frequency][step], in the +2 pi m / M order
};

// A frame of the scene: single-channel, 8- or 16-bit like the scene's first
// frame (expected_depth, -1 for that first frame) and of its size, with no
// value above full_scale (a 16-bit capture read with the 8-bit default of 255
// would give labels hundreds of times too large).
cv::Mat read_frame(const std::string& path, cv::Size expected, int expected_depth, double full_scale) {
  cv::Mat img;
  try {
    img = fpp::read_image(path);
  } catch (const Error& e) {
    throw Error(std::string("import: ") + e.what());
  }
  check(img.channels() == 1, "import: '" + path + "' has " + std::to_string(img.channels()) +
                                 " channels; capture frames must be single-channel (grey)");
  check(img.depth() == CV_8U || img.depth() == CV_16U, "import: '" + path + "' must be 8- or 16-bit");
  check(expected.area() == 0 || img.size() == expected,
        "import: '" + path + "' is " + std::to_string(img.cols) + "x" + std::to_string(img.rows) +
            " but the scene's other frames are " + std::to_string(expected.width) + "x" +
            std::to_string(expected.height));
  const auto bits = [](int depth) { return depth == CV_8U ? std::string("8-bit") : std::string("16-bit"); };
  check(expected_depth < 0 || img.depth() == expected_depth,
        "import: '" + path + "' is " + bits(img.depth()) + " but the scene's HFCF frame is " + bits(expected_depth) +
            ": capture every frame of a scene at one bit depth");
  double max_value = 0;
  cv::minMaxLoc(img, nullptr, &max_value);
  check(max_value <= full_scale,
        "import: '" + path + "' (" + bits(img.depth()) + ") has values up to " +
            std::to_string(static_cast<int>(max_value)) + ", above full_scale " + std::to_string(full_scale) +
            ": set full_scale in the manifest to the sensor's saturation value (e.g. 4095 for 12-bit, 65535 for "
            "16-bit frames)");
  return img;
}

}  // namespace

ImportSummary import_captures(const std::string& manifest_path, const std::string& out, bool progress) {
  check_output_is_not_an_input(out, {manifest_path});
  const fs::path base = fs::path(manifest_path).parent_path();
  auto resolve = [&](const std::string& p) { return fs::path(p).is_absolute() ? p : (base / p).string(); };
  YamlMap root(load_yaml(manifest_path), "", manifest_path);
  std::string calib_path, rig_path;
  root.require("calibration", calib_path);
  root.require("rig", rig_path);
  const RigConfig rig = RigConfig::Load(resolve(rig_path), {}, RigConfig::Use::kImport);
  const fpp::Calibration calib = fpp::load_calibration(resolve(calib_path));
  LabelOptions lo;
  root.get("full_scale", lo.full_scale);
  root.get("amplitude_threshold", lo.amplitude_threshold);
  std::vector<double> vh = {lo.min_height_mm, lo.max_height_mm};
  root.get("valid_height_mm", vh);
  check(vh.size() == 2, "import: valid_height_mm must be [min, max]");
  lo.min_height_mm = vh[0];
  lo.max_height_mm = vh[1];
  lo.Check("import: " + manifest_path);
  check_calibration_matches(rig.fringes, resolve(rig_path), calib, resolve(calib_path));
  std::string crop = "centre";
  std::vector<int> crop_rect, output = {calib.camera.size.width, calib.camera.size.height};
  {
    YamlMap p = root.child("preprocess");
    if (p.has("crop")) {
      try {
        p.require("crop", crop);
      } catch (const Error&) {
        p.require("crop", crop_rect);
        check(crop_rect.size() == 4, "import: preprocess.crop must be centre, none or [x, y, width, height]");
        crop = "rect";
      }
    }
    p.get("output", output);
    p.finish();
  }
  check(crop == "centre" || crop == "none" || crop == "rect",
        "import: preprocess.crop must be centre, none or [x, y, w, h]");
  check(output.size() == 2, "import: preprocess.output must be [width, height]");

  const std::size_t nf = rig.fringes.num_frequencies();
  std::vector<SceneEntry> entries;
  check(root.has("scenes"), "import: the manifest lists no scenes");
  YAML::Node scenes_node;
  root.get("scenes", scenes_node);
  root.finish();
  check(scenes_node.IsSequence() && scenes_node.size() > 0, "import: 'scenes' must be a non-empty list");
  for (std::size_t k = 0; k < scenes_node.size(); ++k) {
    YamlMap s(scenes_node[k], "scenes[" + std::to_string(k) + "]", manifest_path);
    SceneEntry e;
    e.name = "scene_" + std::to_string(k);
    s.get("name", e.name);
    s.require("hfcf", e.hfcf);
    e.hfcf = resolve(e.hfcf);
    YamlMap psp = s.child("psp");
    for (std::size_t i = 0; i < nf; ++i) {
      const std::string freq = fpp::FringeSet::frequency_name(i, nf);
      check(psp.has_child(freq), "import: scene '" + e.name + "' has no PSP frames for the " + freq + " frequency");
      YamlMap f = psp.child(freq);
      std::vector<std::string> frames;
      int sign = 1;
      f.require("frames", frames);
      f.get("shift_sign", sign);
      f.finish();
      check(sign == 1 || sign == -1, "import: shift_sign must be 1 or -1 (scene '" + e.name + "')");
      check(static_cast<int>(frames.size()) == rig.fringes.psp_steps[i],
            "import: scene '" + e.name + "' has " + std::to_string(frames.size()) + " " + freq +
                " frames but the rig's fringe set has " + std::to_string(rig.fringes.psp_steps[i]) + " steps");
      // Frames shot with shifts -2 pi m / M are the +2 pi m / M sequence in the order 0, M-1, ..., 1.
      std::vector<std::string> ordered(frames.size());
      for (std::size_t m = 0; m < frames.size(); ++m)
        ordered[m] = resolve(frames[sign > 0 ? m : (frames.size() - m) % frames.size()]);
      e.psp.push_back(ordered);
    }
    psp.finish();
    s.finish();
    entries.push_back(e);
  }
  {
    std::vector<std::string> inputs = {resolve(rig_path), resolve(calib_path)};
    for (const auto& e : entries) {
      inputs.push_back(e.hfcf);
      for (const auto& f : e.psp) inputs.insert(inputs.end(), f.begin(), f.end());
    }
    check_output_is_not_an_input(out, inputs);
  }

  DatasetInfo info;
  info.kind = "imported";
  info.num_scenes = static_cast<int>(entries.size());
  info.size = {output[0], output[1]};
  info.fringes = rig.fringes;
  info.rig_yaml = rig.ToYaml();
  info.calibration_yaml = fpp::calibration_to_yaml(calib);
  info.labels = lo;
  info.has_truth = false;
  DatasetWriter writer(out, info);
  const std::vector<std::uint8_t> split = make_split(info.num_scenes, 0);
  Progress bar("import", info.num_scenes, progress);
  for (std::size_t k = 0; k < entries.size(); ++k) {
    const SceneEntry& e = entries[k];
    const cv::Mat hfcf = read_frame(e.hfcf, {}, -1, lo.full_scale);
    std::vector<std::vector<cv::Mat>> psp;
    for (const auto& freq : e.psp) {
      std::vector<cv::Mat> frames;
      frames.reserve(freq.size());
      for (const auto& f : freq) frames.push_back(read_frame(f, hfcf.size(), hfcf.depth(), lo.full_scale));
      psp.push_back(frames);
    }
    Preprocess pre;
    pre.output = info.size;
    if (crop == "centre") pre = Preprocess::CentreSquare(hfcf.size(), info.size);
    if (crop == "rect") pre.crop = cv::Rect(crop_rect[0], crop_rect[1], crop_rect[2], crop_rect[3]);
    try {
      pre.Check(hfcf.size());
    } catch (const Error& err) {
      throw Error("import: scene '" + e.name + "' (" + e.hfcf + "): " + err.what());
    }
    const SceneLabels labels = make_labels(hfcf, psp, pre, rig.fringes, calib, lo);
    writer.write(static_cast<int>(k), labels, nullptr, 0, split[k], nlohmann::json{{"name", e.name}}.dump());
    bar.step();
  }
  bar.finish();
  writer.commit();
  return {info.num_scenes};
}

}  // namespace hsure::data
