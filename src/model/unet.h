#pragma once
// HSU-Net and its baselines (docs/method.md section 7).
//
// Encoder: `depth` blocks of widths w, 2w, ..., each followed by 2x2 max
// pooling; bottleneck block of width w 2^depth; decoder: 2x2 stride-2
// transposed-conv upsampling to half the channels, concatenation [skip, up],
// block. Block: 3x3 conv (no bias) -> BN -> ReLU -> Dropout2d -> 3x3 conv
// (no bias) -> BN -> ReLU. Head: 1x1 conv with bias. At w = 64, depth 4
// and 4 outputs this is the article's 31.0 M-parameter network.
//
// Module and parameter names match bench/reference/hsunet.py, so weights
// move between LibTorch and PyTorch by name.
#include <torch/torch.h>

#include <string>

namespace hsure::model {

enum class UpsampleMode { PixelShuffle, Transposed };

struct UNetOptions {
  TORCH_ARG(int64_t, in_channels) = 1;
  TORCH_ARG(int64_t, out_channels) = 4;  // 4: HSU-Net (mu_N, mu_D, log s2_N, log s2_D); 2: enhanced U-Net
  TORCH_ARG(int64_t, width) = 64;
  TORCH_ARG(int64_t, depth) = 4;
  TORCH_ARG(double, dropout) = 0.1;
  // The 2x2 stride-2 transposed convolution is computed either directly or
  // as its exact equivalent (bias-free 1x1 conv to 4x the channels, pixel
  // shuffle, shared bias): same function, same parameters, and several times
  // faster in LibTorch 1.13 on a CPU.
  TORCH_ARG(UpsampleMode, upsample) = UpsampleMode::PixelShuffle;
  // false: the parameters are allocated but not drawn, for a network whose
  // weights are read next (load_snapshot). LibTorch 1.13 draws uniform
  // numbers one at a time on one thread: for 12 width-64 networks the draws
  // took longer than reading their snapshots (docs/performance.md).
  TORCH_ARG(bool, initialise) = true;
};

// torch.nn.Conv2d(in, out, kernel, padding=kernel // 2, bias=bias): its
// parameters (weight [out, in, k, k], bias [out] or none), their names, its
// initialisation and its forward pass, where the initialisation can be left
// out (UNetOptions::initialise), which torch::nn::Conv2d cannot.
class Conv2dImpl : public torch::nn::Module {
 public:
  Conv2dImpl(int64_t in, int64_t out, int64_t kernel, bool bias, bool initialise);
  torch::Tensor forward(const torch::Tensor& x);
  int64_t out_channels() const { return weight.size(0); }
  torch::Tensor weight, bias;
};
TORCH_MODULE(Conv2d);

class ConvBlockImpl : public torch::nn::Module {
 public:
  ConvBlockImpl(int64_t in, int64_t out, double dropout, bool initialise = true);
  torch::Tensor forward(const torch::Tensor& x);
  Conv2d conv1{nullptr}, conv2{nullptr};
  torch::nn::BatchNorm2d bn1{nullptr}, bn2{nullptr};
  torch::nn::Dropout2d drop{nullptr};
};
TORCH_MODULE(ConvBlock);

// Parameters laid out exactly as torch.nn.ConvTranspose2d(in, out, 2, stride=2):
// weight [in, out, 2, 2], bias [out].
class UpsampleImpl : public torch::nn::Module {
 public:
  UpsampleImpl(int64_t in, int64_t out, UpsampleMode mode, bool initialise = true);
  torch::Tensor forward(const torch::Tensor& x);
  torch::Tensor weight, bias;
  UpsampleMode mode;
};
TORCH_MODULE(Upsample);

class UNetImpl : public torch::nn::Module {
 public:
  explicit UNetImpl(const UNetOptions& options = {});
  // x: [B, in, H, W] of any H, W: padded (replicate) to a multiple of 2^depth and cropped back.
  torch::Tensor forward(torch::Tensor x);
  const UNetOptions& options() const { return options_; }
  void set_upsample(UpsampleMode mode);
  int64_t num_parameters() const;

  torch::nn::ModuleList enc{nullptr}, up{nullptr}, dec{nullptr};
  ConvBlock bottleneck{nullptr};
  Conv2d head{nullptr};

 private:
  UNetOptions options_;
};
TORCH_MODULE(UNet);

// Networks by name: "hsunet" (4 outputs) or "unet" (the enhanced U-Net baseline, 2 outputs).
// initialise = false leaves the parameters undrawn (UNetOptions::initialise).
UNet make_network(const std::string& kind, int64_t width, int64_t depth, double dropout, bool initialise = true);

// The log-variance channels are bounded smoothly to [lo, hi]: identity well
// inside, softplus-saturated at the ends, so gradients never vanish abruptly
// and exp() can neither overflow nor reach zero (docs/training.md).
torch::Tensor bound_log_variance(const torch::Tensor& raw, double lo, double hi);

// Dropout2d layers on (MC dropout) or off, independently of BatchNorm's mode.
void set_dropout_active(UNet& net, bool active);

// MC dropout: Dropout2d layers stay stochastic while BatchNorm uses its
// running statistics; T passes give the mean and variance of the outputs.
struct McDropoutResult {
  torch::Tensor mean, variance;  // [B, C, H, W]
};
McDropoutResult mc_dropout_predict(UNet& net, const torch::Tensor& x, int passes);

}  // namespace hsure::model
