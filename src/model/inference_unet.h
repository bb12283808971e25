#pragma once
// An inference-only copy of a trained UNet: BatchNorm folded into the
// preceding convolutions (W' = W g / sqrt(v + eps), b' = b - m g / sqrt(v + eps)),
// dropout removed, the transposed convolutions as 1x1 conv + pixel shuffle,
// channels-last weights, optionally in bf16; in bf16 on the CPU the 3x3
// convolutions run with their ReLU fused (model::FusedConvRelu) where the
// build has the shared oneDNN. The same function as the eval-mode network up
// to rounding (tests/test_model.cpp bounds it).
#include <torch/torch.h>

#include <memory>

#include "model/fused_conv.h"
#include "model/unet.h"

namespace hsure::model {

class InferenceUNetImpl : public torch::nn::Module {
 public:
  // fuse_relu: the oneDNN conv + ReLU primitives for bf16 where available
  // (off only to measure what they gain).
  InferenceUNetImpl(UNet& trained, torch::ScalarType dtype = torch::kFloat32, bool fuse_relu = true);
  // x: [B, in, H, W] float32; returns float32 outputs like UNet::forward in eval mode.
  torch::Tensor forward(torch::Tensor x);

 private:
  struct Conv {
    torch::Tensor w, b;
    std::shared_ptr<FusedConvRelu> fused;  // set for the 3x3 convolutions of a bf16 network
  };
  torch::Tensor conv(const torch::Tensor& x, const Conv& c, int64_t padding) const;
  torch::Tensor conv_relu(const torch::Tensor& x, const Conv& c) const;
  std::vector<std::array<Conv, 2>> enc_, dec_;
  std::array<Conv, 2> bottleneck_;
  std::vector<Conv> up_;
  Conv head_;
  int64_t depth_, in_channels_, padded_channels_;
  torch::ScalarType dtype_;
};
TORCH_MODULE(InferenceUNet);

}  // namespace hsure::model
