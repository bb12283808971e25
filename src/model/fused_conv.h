#pragma once
// A convolution with its bias and ReLU in one oneDNN primitive (ReLU as a
// post-op), for bf16 channels-last CPU tensors: ATen 1.13 runs the ReLU as a
// separate pass over the activation. Available where the build found the
// system oneDNN that LibTorch itself uses (src/model/CMakeLists.txt);
// results are bitwise those of ATen's conv2d + relu (tests/test_model.cpp).
#include <torch/torch.h>

#include <memory>

namespace hsure::model {

class FusedConvRelu {
 public:
  // weight [O, I, kh, kw] and bias [O], bf16; stride 1, the given padding.
  FusedConvRelu(const torch::Tensor& weight, const torch::Tensor& bias, int64_t padding);
  ~FusedConvRelu();
  // x: [N, I, H, W] bf16 channels-last on the CPU; returns relu(conv(x)) likewise.
  torch::Tensor operator()(const torch::Tensor& x) const;
  static bool available();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hsure::model
