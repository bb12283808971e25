#pragma once
// An inference-only copy of a trained UNet: BatchNorm folded into the
// preceding convolutions (W' = W g / sqrt(v + eps), b' = b - m g / sqrt(v + eps)),
// dropout removed, the transposed convolutions as 1x1 conv + pixel shuffle,
// channels-last weights, optionally in bf16; on the CPU the whole pass runs
// as one oneDNN plan (model::DnnlUNet, bf16 or float32) where the build has
// the shared oneDNN and oneDNN has kernels of that type for the CPU. The same
// function as the eval-mode network up to rounding (tests/test_model.cpp
// bounds it).
#include <torch/torch.h>

#include <memory>
#include <optional>
#include <vector>

#include "model/dnnl_unet.h"
#include "model/unet.h"

namespace hsure::model {

class InferenceUNetImpl : public torch::nn::Module {
 public:
  // use_dnnl: the oneDNN plan (bf16 or float32) on the CPU where available
  // (off only to measure what it gains over ATen's convolutions).
  // channels_last: the ATen path's memory format; by default channels-last
  // except for fp32 on CPUs without AVX-512, where ATen's fp32 convolutions
  // are faster on NCHW (docs/performance.md).
  InferenceUNetImpl(UNet& trained, torch::ScalarType dtype = torch::kFloat32, bool use_dnnl = true,
                    std::optional<bool> channels_last = std::nullopt);
  // x: [B, in, H, W] float32; returns float32 outputs like UNet::forward in eval mode.
  torch::Tensor forward(torch::Tensor x);
  // The one-time work of the first forward() of inputs of this shape
  // [B, C, H, W] on the calling thread's thread count, without running it
  // (DnnlUNet::prepare, with `workspaces` sets of buffers); nothing on ATen.
  void prepare(const std::vector<int64_t>& shape, int workspaces = 1) const;
  bool uses_dnnl() const { return dnnl_ != nullptr; }
  // The oneDNN plan, or null where the pass runs on ATen.
  const DnnlUNet* dnnl() const { return dnnl_.get(); }

 private:
  using Conv = FoldedConv;
  // H or W padded (replicated) up to a multiple of 2^depth.
  int64_t padded_size(int64_t size) const;
  torch::Tensor conv(const torch::Tensor& x, const Conv& c, int64_t padding) const;
  torch::Tensor conv_relu(const torch::Tensor& x, const Conv& c) const;
  std::vector<std::array<Conv, 2>> enc_, dec_;
  std::array<Conv, 2> bottleneck_;
  std::vector<Conv> up_;
  Conv head_;
  int64_t depth_, in_channels_, padded_channels_;
  at::MemoryFormat format_;
  torch::ScalarType dtype_;
  std::shared_ptr<DnnlUNet> dnnl_;
};
TORCH_MODULE(InferenceUNet);

// Every network's forward(x), in order. With lanes > 1 (0: auto_lanes), and
// where the networks run as oneDNN plans, up to `lanes` networks run at the
// same time, the calling thread's OpenMP threads split between them: on
// this 2-core AMX CPU one network per core is faster than each network on
// both cores, whose small deep layers cannot keep two cores' tiles busy
// (docs/performance.md). Otherwise one after another with all threads.
// Exceptions of any network are rethrown.
std::vector<torch::Tensor> forward_concurrently(std::vector<InferenceUNet>& nets, const torch::Tensor& x, int lanes);

// The one-time work of forward_concurrently(nets, x, lanes) for x of this
// shape, without running it: each network prepared on the thread count it
// will run with, and a set of buffers per lane.
void prepare_concurrently(std::vector<InferenceUNet>& nets, const std::vector<int64_t>& shape, int lanes);

// InferenceUNet(trained[k], dtype) for every k, in eval mode; two or more at
// the same time where the networks will run as oneDNN plans.
std::vector<InferenceUNet> fold_concurrently(std::vector<UNet>& trained, torch::ScalarType dtype);

// The lanes forward_concurrently uses when asked for 0 (auto), and the
// most it uses: one per thread where the networks run as oneDNN plans,
// otherwise 1.
int auto_lanes(const std::vector<InferenceUNet>& nets);

}  // namespace hsure::model
