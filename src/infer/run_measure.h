#pragma once
// `hsure-infer measure` and `hsure-infer ftp` over an HDF5 dataset split.
#include <torch/torch.h>

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "fpp/uncertainty.h"
#include "infer/ensemble.h"

namespace hsure::infer {

// Captured HFCF frames instead of a dataset: single images, or the sorted
// images of a folder (a sequence), with the ROI crop and INTER_AREA
// downsampling of `hsure-data import`.
struct CaptureInput {
  std::vector<std::string> frames;  // files or folders
  std::string calib, rig;           // calibration (output resolution) and rig (fringe set)
  std::string crop = "centre";      // centre | none
  double full_scale = 255.0, amplitude_threshold = 0.03;
  double min_height_mm = -1e9, max_height_mm = 1e9;
};

struct MeasureRequest {
  std::vector<std::string> runs;          // run directories, high -> low
  std::string data, split = "auto", out;  // data empty: use `captures`; split: see effective_split
  CaptureInput captures;
  int snapshots = kAllSnapshots;  // or the last N
  int mc_passes = 0;              // > 0: MC dropout with the last snapshot
  std::uint64_t mc_seed = 0;      // seeds MC dropout's masks: the same command gives the same file
  fpp::EnsembleWeights ensemble_weights = fpp::EnsembleWeights::kEqual;  // how the snapshots are combined
  Precision precision = Precision::Fp32;
  bool recalibration = true;
  bool eager = false;   // the training networks instead of the folded inference copies
  bool stream = false;  // decode, infer and write in a pipeline (sequences)
  int maps = 0;         // colour-mapped PNGs and a PLY for the first `maps` frames
  int batch = 4;
  int lanes = 0;            // networks side by side (0: auto, one per thread for the oneDNN plans)
  bool tune_lanes = false;  // time one ensemble pass each way in the setup and keep the faster (infer::tune_lanes)
  torch::Device device = torch::kCPU;
  std::string name;  // method name stored in the file ("hsunet-ensemble", ...)
};

// Returns the per-stage timings (seconds) and frame counts.
nlohmann::json run_measure(const MeasureRequest& request);
nlohmann::json run_ftp(const std::string& data, const std::string& split, const std::string& out, int maps);

std::vector<int> select_split(const std::vector<std::uint8_t>& split, const std::string& name);

// The split a --split value means for a dataset: "auto" is every scene of an
// imported dataset (captures are measured whole; their random train/val/test
// split serves training) and the test split of a simulated one; any other
// value is itself.
std::string effective_split(const std::string& requested, const std::string& dataset_kind);

}  // namespace hsure::infer
