#pragma once
// Prediction files of hsure-infer (docs/inference.md): the same per-scene
// layout as datasets, one row per inferred frame.
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>

#include "infer/measure.h"

namespace hsure::infer {

class PredictionWriter {
 public:
  // Writes into a temporary file next to path; commit() renames it.
  PredictionWriter(const std::string& path, int frames, int frequencies, cv::Size size, bool uncertainty,
                   const nlohmann::json& attributes);
  ~PredictionWriter();
  void write(int row, int scene_index, const FrameResult& r);
  void commit(const nlohmann::json& timings);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

class PredictionReader {
 public:
  explicit PredictionReader(const std::string& path);
  ~PredictionReader();
  int size() const;
  int scene_index(int row) const;
  bool has(const std::string& name) const;
  const nlohmann::json& attributes() const;
  cv::Size frame_size() const;  // checked against every map when the file is opened
  int frequencies() const;
  cv::Mat map(const std::string& name, int row, int freq = -1) const;  // CV_32F
  cv::Mat order(int row, int freq) const;                              // CV_32S
  cv::Mat mask(int row) const;                                         // CV_8U

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hsure::infer
