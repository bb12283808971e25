#pragma once
// An inference-only copy of a trained UNet: BatchNorm folded into the
// preceding convolutions (W' = W g / sqrt(v + eps), b' = b - m g / sqrt(v + eps)),
// dropout removed, the transposed convolutions as 1x1 conv + pixel shuffle,
// channels-last weights, optionally in bf16. The same function as the eval-mode
// network up to rounding (tests/test_model.cpp bounds it).
#include <torch/torch.h>

#include "model/unet.h"

namespace hsure::model {

class InferenceUNetImpl : public torch::nn::Module {
 public:
  InferenceUNetImpl(UNet& trained, torch::ScalarType dtype = torch::kFloat32);
  // x: [B, in, H, W] float32; returns float32 outputs like UNet::forward in eval mode.
  torch::Tensor forward(torch::Tensor x);

 private:
  struct Conv {
    torch::Tensor w, b;
  };
  torch::Tensor conv(const torch::Tensor& x, const Conv& c, int64_t padding) const;
  std::vector<std::array<Conv, 2>> enc_, dec_;
  std::array<Conv, 2> bottleneck_;
  std::vector<Conv> up_;
  Conv head_;
  int64_t depth_, in_channels_, padded_channels_;
  torch::ScalarType dtype_;
};
TORCH_MODULE(InferenceUNet);

}  // namespace hsure::model
