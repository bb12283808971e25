#pragma once
// `hsure-data simulate`: scenes -> rendered frames -> labels -> one HDF5 file.
#include <string>

#include "data/rig.h"
#include "data/scene.h"

namespace hsure::data {

struct SimulateOptions {
  std::string out;          // dataset path (.h5)
  int sequence = 0;         // > 0: one dynamic sequence of this many frames
  std::string dump_frames;  // optional folder: sensor frames as PNG plus an import manifest
  // Optional: render with this measured calibration (hsure-calib) instead of
  // the rig file's virtual geometry, in its reference plane's frame.
  std::string calibration;
  bool progress = true;  // progress bar on stderr
  std::string rig_yaml;  // effective configurations, stored in the file
  std::string scene_yaml;
  // Shard shard_index of shard_count: global scenes shard_range(n, I, N),
  // each from its global seed, so merged shards equal the whole dataset.
  int shard_index = 0, shard_count = 1;
};

struct SimulateSummary {
  int scenes = 0;
  double seconds = 0;
  double scenes_per_minute = 0;
  double mask_fraction = 0;  // mean over scenes
};

SimulateSummary simulate(const RigConfig& rig, const SceneConfig& scenes, const SimulateOptions& options);

}  // namespace hsure::data
