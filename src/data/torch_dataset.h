#pragma once
// A LibTorch dataset over an HSURE HDF5 file for one frequency: the input
// HFCF scaled to [0, 1], the targets (N*, D*) of that frequency and the
// composite mask. get() may be called from DataLoader worker threads (the
// reader serialises HDF5 access).
#include <torch/torch.h>

#include <memory>
#include <string>
#include <vector>

#include "data/dataset.h"

namespace hsure::data {

struct FringeExample {
  torch::Tensor input;   // [1, H, W] float32 in [0, 1]
  torch::Tensor target;  // [2, H, W] float32: N*, D*
  torch::Tensor mask;    // [1, H, W] float32 0/1
  std::int64_t scene = -1;
};

struct FringeBatch {
  torch::Tensor input, target, mask;  // stacked along dim 0
  std::vector<std::int64_t> scenes;
};
FringeBatch collate(const std::vector<FringeExample>& examples);

class FringeDataset : public torch::data::datasets::Dataset<FringeDataset, FringeExample> {
 public:
  // frequency: "high", "mid", "low"; split: kTrain, kVal or kTest.
  FringeDataset(const std::string& path, const std::string& frequency, Split split);
  FringeExample get(std::size_t index) override;
  torch::optional<std::size_t> size() const override { return scenes_.size(); }
  const std::vector<int>& scenes() const { return scenes_; }
  const DatasetInfo& info() const { return reader_->info(); }

 private:
  std::shared_ptr<DatasetReader> reader_;
  int frequency_ = 0;
  std::vector<int> scenes_;
};

}  // namespace hsure::data
