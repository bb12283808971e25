#pragma once
// The HDF5 dataset file (docs/dataset.md). Maps are stored per scene with a
// leading scene axis, chunked one scene at a time and deflate-compressed;
// object modification times are not recorded, so the same inputs give a
// bitwise-identical file. The library is HDF5's serial build: every call
// goes through one process-wide lock, so readers may be shared by threads.
#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "data/labels.h"
#include "data/render.h"
#include "fpp/pattern.h"

namespace hsure::data {

constexpr const char* kGeneratorVersion = "hsure-sim 1";
enum Split : std::uint8_t { kTrain = 0, kVal = 1, kTest = 2 };

struct DatasetInfo {
  std::string kind = "simulated";  // or "imported"
  std::string generator_version = kGeneratorVersion;
  int num_scenes = 0;
  cv::Size size;  // output (camera) resolution
  fpp::FringeSet fringes;
  std::string rig_yaml, calibration_yaml, scene_config_yaml;
  LabelOptions labels;
  int sequence_frames = 0;  // > 0 for a dynamic sequence
  bool has_truth = true;
  std::uint64_t seed = 0;
  // A shard of a larger dataset (hsure-data simulate --shard): it holds global
  // scenes [first_scene, first_scene + num_scenes) of total_scenes, with their
  // global split. shard_count == 1 for a whole dataset.
  int shard_index = 0, shard_count = 1, first_scene = 0, total_scenes = 0;
};

// 8:1:1 train/val/test, deterministic in the seed.
std::vector<std::uint8_t> make_split(int n, std::uint64_t seed);

// Scenes [begin, end) of shard `index` of `count` over n scenes: contiguous,
// sizes differing by at most one. Throws for an empty or invalid shard.
std::pair<int, int> shard_range(int n, int index, int count);

class DatasetWriter {
 public:
  // Writes into a temporary file next to path; commit() renames it.
  DatasetWriter(const std::string& path, const DatasetInfo& info);
  ~DatasetWriter();
  DatasetWriter(const DatasetWriter&) = delete;
  DatasetWriter& operator=(const DatasetWriter&) = delete;
  void write(int index, const SceneLabels& labels, const GroundTruth* truth, std::uint64_t seed, std::uint8_t split,
             const std::string& scene_json);
  void commit();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The network's input from an HFCF frame stored as CV_8U: HFCF / 255 in
// CV_32F, the one normalisation of training and inference (captures with
// another full scale are quantised to 8 bits first, as the datasets are).
cv::Mat network_input(const cv::Mat& hfcf_u8);

class DatasetReader {
 public:
  explicit DatasetReader(const std::string& path);
  ~DatasetReader();
  const DatasetInfo& info() const;
  int size() const;
  const std::vector<std::uint8_t>& split() const;
  // Frequency index by name ("high", "mid", "low" or "f1".."fN"); throws for an unknown one.
  int frequency_index(const std::string& name) const;
  cv::Mat hfcf(int scene) const;  // CV_8U
  cv::Mat mask(int scene) const;  // CV_8U 0/1
  // A float map: per-frequency maps (n_star, d_star, modulation, phase_psp,
  // truth/phase) need freq; the others (height_psp_mm, truth/height_mm,
  // truth/projector_coord) take freq = -1.
  cv::Mat map(const std::string& name, int scene, int freq = -1) const;
  cv::Mat map_u8(const std::string& name, int scene) const;  // truth/object_id, truth/shadow
  std::uint64_t seed(int scene) const;
  std::string scene_json(int scene) const;
  bool has(const std::string& name) const;
  // The scene's labels and (for simulated data) ground truth, as written.
  SceneLabels labels(int scene) const;
  GroundTruth truth(int scene) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hsure::data
