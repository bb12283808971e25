#include "model/unet.h"

#include "util/error.h"

#include <cmath>
#include <stdexcept>

namespace hsure::model {

namespace F = torch::nn::functional;

namespace {
// torch.nn.Conv2d's and ConvTranspose2d's reset_parameters: the weight
// kaiming_uniform with a = sqrt(5), the bias (where there is one) uniform in
// +-1/sqrt(fan_in), fan_in = weight.size(1) * kh * kw for both layouts.
void initialise_like_pytorch(torch::Tensor& weight, torch::Tensor& bias) {
  torch::nn::init::kaiming_uniform_(weight, std::sqrt(5.0));
  if (!bias.defined()) return;
  const double bound = 1.0 / std::sqrt(static_cast<double>(weight.size(1) * weight.size(2) * weight.size(3)));
  torch::nn::init::uniform_(bias, -bound, bound);
}
}  // namespace

Conv2dImpl::Conv2dImpl(int64_t in, int64_t out, int64_t kernel, bool with_bias, bool initialise) {
  // Registered as torch::nn::Conv2d registers them (a bias-free one has an
  // undefined "bias", which save and load skip), so that snapshots and
  // checkpoints read and write the same keys and the optimiser sees the
  // same parameters in the same order.
  weight = register_parameter("weight", torch::empty({out, in, kernel, kernel}));
  bias = register_parameter("bias", with_bias ? torch::empty({out}) : torch::Tensor(), with_bias);
  if (initialise) initialise_like_pytorch(weight, bias);
}

torch::Tensor Conv2dImpl::forward(const torch::Tensor& x) {
  return torch::conv2d(x, weight, bias, 1, weight.size(2) / 2);
}

ConvBlockImpl::ConvBlockImpl(int64_t in, int64_t out, double dropout, bool initialise) {
  conv1 = register_module("conv1", Conv2d(in, out, 3, false, initialise));
  bn1 = register_module("bn1", torch::nn::BatchNorm2d(out));
  drop = register_module("drop", torch::nn::Dropout2d(dropout));
  conv2 = register_module("conv2", Conv2d(out, out, 3, false, initialise));
  bn2 = register_module("bn2", torch::nn::BatchNorm2d(out));
}

torch::Tensor ConvBlockImpl::forward(const torch::Tensor& x) {
  auto y = drop(torch::relu(bn1(conv1(x))));
  return torch::relu(bn2(conv2(y)));
}

UpsampleImpl::UpsampleImpl(int64_t in, int64_t out, UpsampleMode mode_, bool initialise) : mode(mode_) {
  weight = register_parameter("weight", torch::empty({in, out, 2, 2}));
  bias = register_parameter("bias", torch::empty({out}));
  if (initialise) initialise_like_pytorch(weight, bias);
}

torch::Tensor UpsampleImpl::forward(const torch::Tensor& x) {
  if (mode == UpsampleMode::Transposed)
    return F::conv_transpose2d(x, weight, F::ConvTranspose2dFuncOptions().bias(bias).stride(2));
  // out[c, 2y+i, 2x+j] = sum_k x[k, y, x] W[k, c, i, j] + b[c]: a 1x1 conv whose
  // output channel c*4 + i*2 + j holds W[:, c, i, j] and b[c], then pixel
  // shuffle. The bias inside the convolution, not added after it: under
  // bf16 autocast a float32 bias added to the bf16 output promoted the
  // upsampled activation, the concatenation with its skip and their
  // gradients to float32, each converted back at the next convolution.
  const int64_t in = weight.size(0), out = weight.size(1);
  const auto w1 = weight.permute({1, 2, 3, 0}).reshape({out * 4, in, 1, 1});
  return F::pixel_shuffle(torch::conv2d(x, w1, bias.repeat_interleave(4)), F::PixelShuffleFuncOptions(2));
}

UNetImpl::UNetImpl(const UNetOptions& o) : options_(o) {
  if (o.width() < 1 || o.depth() < 1 || o.in_channels() < 1 || o.out_channels() < 1)
    throw Error("UNet width, depth and channel counts must be positive");
  if (o.dropout() < 0 || o.dropout() >= 1) throw Error("UNet dropout must be in [0, 1)");
  enc = register_module("enc", torch::nn::ModuleList());
  up = register_module("up", torch::nn::ModuleList());
  dec = register_module("dec", torch::nn::ModuleList());
  int64_t in = o.in_channels();
  for (int64_t k = 0; k < o.depth(); ++k) {
    const int64_t w = o.width() << k;
    enc->push_back(ConvBlock(in, w, o.dropout(), o.initialise()));
    in = w;
  }
  const int64_t wb = o.width() << o.depth();
  bottleneck = register_module("bottleneck", ConvBlock(in, wb, o.dropout(), o.initialise()));
  in = wb;
  for (int64_t k = o.depth() - 1; k >= 0; --k) {
    const int64_t w = o.width() << k;
    up->push_back(Upsample(in, in / 2, o.upsample(), o.initialise()));
    dec->push_back(ConvBlock(in / 2 + w, w, o.dropout(), o.initialise()));
    in = w;
  }
  head = register_module("head", Conv2d(in, o.out_channels(), 1, true, o.initialise()));
}

void UNetImpl::set_upsample(UpsampleMode mode) {
  options_.upsample(mode);
  for (const auto& m : *up) m->as<UpsampleImpl>()->mode = mode;
}

int64_t UNetImpl::num_parameters() const {
  int64_t n = 0;
  for (const auto& p : parameters()) n += p.numel();
  return n;
}

torch::Tensor UNetImpl::forward(torch::Tensor x) {
  if (x.dim() != 4 || x.size(1) != options_.in_channels())
    throw Error("UNet input must be [batch, " + std::to_string(options_.in_channels()) + ", height, width]");
  const int64_t H = x.size(2), W = x.size(3), m = int64_t(1) << options_.depth();
  const int64_t ph = (m - H % m) % m, pw = (m - W % m) % m;
  if (ph || pw) x = F::pad(x, F::PadFuncOptions({0, pw, 0, ph}).mode(torch::kReplicate));
  std::vector<torch::Tensor> skips;
  for (const auto& block : *enc) {
    x = block->as<ConvBlockImpl>()->forward(x);
    skips.push_back(x);
    x = F::max_pool2d(x, F::MaxPool2dFuncOptions(2).stride(2));
  }
  x = bottleneck(x);
  for (std::size_t k = 0; k < up->size(); ++k) {
    x = up[k]->as<UpsampleImpl>()->forward(x);
    x = torch::cat({skips[skips.size() - 1 - k], x}, 1);
    x = dec[k]->as<ConvBlockImpl>()->forward(x);
  }
  x = head(x);
  if (ph || pw) x = x.slice(2, 0, H).slice(3, 0, W);
  return x;
}

UNet make_network(const std::string& kind, int64_t width, int64_t depth, double dropout, bool initialise) {
  if (kind != "hsunet" && kind != "unet") throw Error("unknown network '" + kind + "': use hsunet or unet");
  return UNet(UNetOptions()
                  .out_channels(kind == "hsunet" ? 4 : 2)
                  .width(width)
                  .depth(depth)
                  .dropout(dropout)
                  .initialise(initialise));
}

torch::Tensor bound_log_variance(const torch::Tensor& raw, double lo, double hi) {
  const auto upper = hi - F::softplus(hi - raw);
  return lo + F::softplus(upper - lo);
}

void set_dropout_active(UNet& net, bool active) {
  for (const auto& m : net->modules(false))
    if (auto* d = m->as<torch::nn::Dropout2dImpl>()) d->train(active);
}

McDropoutResult mc_dropout_predict(UNet& net, const torch::Tensor& x, int passes) {
  if (passes < 2) throw Error("MC dropout needs at least 2 passes");
  torch::NoGradGuard no_grad;
  const bool was_training = net->is_training();
  net->eval();
  set_dropout_active(net, true);
  torch::Tensor sum, sum2;
  for (int t = 0; t < passes; ++t) {
    const auto y = net->forward(x).to(torch::kFloat64);
    sum = t ? sum + y : y;
    sum2 = t ? sum2 + y * y : y * y;
  }
  net->train(was_training);
  const auto mean = sum / passes;
  return {mean.to(x.scalar_type()), (sum2 / passes - mean * mean).clamp_min(0).to(x.scalar_type())};
}

}  // namespace hsure::model
