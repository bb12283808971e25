#pragma once
// The capture manifest of `hsure-data import` (docs/dataset.md, "Real
// captures"): one typed owner for its schema, read by the import and
// written by `hsure-data simulate --dump-frames`.
#include <string>
#include <vector>

#include "data/labels.h"

namespace hsure::data {

// The phase-shifted frames of one frequency of a captured scene, in the
// order listed; shift_sign 1: I_m = A + B cos(phi - 2 pi m / M), -1: +.
struct PspFrames {
  std::string frequency;  // high, mid, low (FringeSet::frequency_name)
  std::vector<std::string> frames;
  int shift_sign = 1;
};

struct CaptureScene {
  std::string name;  // default scene_<k>
  std::string hfcf;
  std::vector<PspFrames> psp;  // in the manifest's order
};

struct CaptureManifest {
  // Paths as written: relative ones are relative to the manifest's folder (resolve()).
  std::string calibration, rig;
  std::string crop = "centre";  // centre | none | rect (crop_rect)
  std::vector<int> crop_rect;   // [x, y, width, height] for rect
  std::vector<int> output;      // [width, height]; empty: the calibration's camera size
  LabelOptions labels;          // full_scale, amplitude_threshold, valid_height_mm
  std::vector<CaptureScene> scenes;

  // Reads and checks a manifest file: every key known (others refused),
  // types and shapes, the label options; `source` is the manifest's path,
  // named in every message and the base of resolve().
  static CaptureManifest Load(const std::string& path);
  // The same document (Load(ToYaml()) gives this manifest back).
  std::string ToYaml() const;
  // path made absolute against the manifest's folder (as given when already absolute).
  std::string resolve(const std::string& path) const;
  // The scene's frames of one frequency, reordered into the +2 pi m / M
  // sequence of shift_sign 1 and resolved; throws naming the scene when the
  // frequency is missing.
  std::vector<std::string> psp_frames(const CaptureScene& scene, const std::string& frequency) const;

  std::string source;  // the file it was loaded from (empty: not loaded)
};

}  // namespace hsure::data
