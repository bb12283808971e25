#pragma once
// `hsure-infer measure` and `hsure-infer ftp` over an HDF5 dataset split.
#include <torch/torch.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "infer/ensemble.h"

namespace hsure::infer {

struct MeasureRequest {
  std::vector<std::string> runs;  // run directories, high -> low
  std::string data, split = "test", out;
  SnapshotChoice snapshots = SnapshotChoice::All;
  int mc_passes = 0;              // > 0: MC dropout with the last snapshot
  InferPrecision precision = InferPrecision::Fp32;
  bool recalibration = true;
  int maps = 0;                   // colour-mapped PNGs and a PLY for the first `maps` frames
  int batch = 4;
  torch::Device device = torch::kCPU;
  std::string name;               // method name stored in the file ("hsunet-ensemble", ...)
};

// Returns the per-stage timings (seconds) and frame counts.
nlohmann::json run_measure(const MeasureRequest& request);
nlohmann::json run_ftp(const std::string& data, const std::string& split, const std::string& out, int maps);

// True when /proc/cpuinfo lists avx512_bf16 or amx_bf16.
bool cpu_has_native_bf16();

std::vector<int> select_split(const std::vector<std::uint8_t>& split, const std::string& name);

}  // namespace hsure::infer
