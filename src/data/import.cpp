#include "data/import.h"

#include <nlohmann/json.hpp>

#include <algorithm>

#include "data/dataset.h"
#include "data/labels.h"
#include "data/manifest.h"
#include "data/rig.h"
#include "fpp/image_io.h"
#include "util/atomic_file.h"
#include "util/error.h"
#include "util/progress.h"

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
  const CaptureManifest manifest = CaptureManifest::Load(manifest_path);
  const std::string rig_path = manifest.resolve(manifest.rig), calib_path = manifest.resolve(manifest.calibration);
  const RigConfig rig = RigConfig::Load(rig_path, {}, RigConfig::Use::kImport);
  const fpp::Calibration calib = fpp::load_calibration(calib_path);
  const LabelOptions& lo = manifest.labels;
  check_calibration_matches(rig.fringes, rig_path, calib, calib_path);
  const std::vector<int> output =
      manifest.output.empty() ? std::vector<int>{calib.camera.size.width, calib.camera.size.height} : manifest.output;

  const std::size_t nf = rig.fringes.num_frequencies();
  std::vector<std::string> freqs;
  for (std::size_t i = 0; i < nf; ++i) freqs.push_back(fpp::FringeSet::frequency_name(i, nf));
  std::vector<SceneEntry> entries;
  for (const CaptureScene& scene : manifest.scenes) {
    for (const auto& f : scene.psp)
      check(std::find(freqs.begin(), freqs.end(), f.frequency) != freqs.end(),
            "import: scene '" + scene.name + "' lists PSP frames for '" + f.frequency +
                "', which is not a frequency of the rig's fringe set (" + std::to_string(nf) +
                " frequencies: " + freqs.front() + " .. " + freqs.back() + ")");
    SceneEntry e;
    e.name = scene.name;
    e.hfcf = manifest.resolve(scene.hfcf);
    for (std::size_t i = 0; i < nf; ++i) {
      std::vector<std::string> frames = manifest.psp_frames(scene, freqs[i]);
      check(static_cast<int>(frames.size()) == rig.fringes.psp_steps[i],
            "import: scene '" + e.name + "' has " + std::to_string(frames.size()) + " " + freqs[i] +
                " frames but the rig's fringe set has " + std::to_string(rig.fringes.psp_steps[i]) + " steps");
      e.psp.push_back(std::move(frames));
    }
    entries.push_back(e);
  }
  {
    std::vector<std::string> inputs = {rig_path, calib_path};
    for (const auto& e : entries) {
      inputs.push_back(e.hfcf);
      for (const auto& f : e.psp) inputs.insert(inputs.end(), f.begin(), f.end());
    }
    check_output_is_not_an_input(out, inputs);
  }
  const std::string& crop = manifest.crop;
  const std::vector<int>& crop_rect = manifest.crop_rect;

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
