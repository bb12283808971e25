#pragma once
// Snapshot files (snapshots/epoch_NNNN.pt of a run directory, and the model
// part of checkpoints): the network's weights with its metadata, written by
// training and read by inference.
#include <torch/torch.h>

#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "model/unet.h"

namespace hsure::model {

struct Snapshot {
  UNet net{nullptr};
  nlohmann::json meta;  // kind, width, depth, dropout, epoch, frequency, logvar bounds, input_size
};
// Writes an archive to path atomically: write(tmp) saves it under the
// temporary name; a LibTorch failure (e.g. a full disk) throws hsure::Error.
void save_archive_atomic(const std::string& path, const std::function<void(const std::string& tmp)>& write);
// Written atomically; a failed write (e.g. a full disk) throws hsure::Error.
void save_snapshot(const std::string& path, UNet& net, const nlohmann::json& meta);
// Throws hsure::Error for a missing, truncated or foreign file.
Snapshot load_snapshot(const std::string& path, torch::Device device = torch::kCPU);

}  // namespace hsure::model
