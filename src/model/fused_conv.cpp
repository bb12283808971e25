#include "model/fused_conv.h"

#include <map>
#include <mutex>
#include <stdexcept>
#include <tuple>

#ifdef HSURE_HAVE_DNNL
#include <oneapi/dnnl/dnnl.hpp>
#endif

namespace hsure::model {

#ifdef HSURE_HAVE_DNNL

namespace {
using dt = dnnl::memory::data_type;
using tag = dnnl::memory::format_tag;

dnnl::engine& cpu_engine() {
  static dnnl::engine engine(dnnl::engine::kind::cpu, 0);
  return engine;
}
}  // namespace

struct FusedConvRelu::Impl {
  torch::Tensor weight, bias;  // bf16; the weight channels-last (oneDNN's ohwi)
  int64_t padding;
  // One primitive and its reordered weights per input size.
  struct Prepared {
    dnnl::convolution_forward conv;
    dnnl::memory weights;
    dnnl::memory::desc src, dst, bias, scratchpad;
  };
  mutable std::map<std::tuple<int64_t, int64_t, int64_t>, Prepared> cache;
  mutable std::mutex mutex;

  const Prepared& prepare(int64_t n, int64_t h, int64_t w) const {
    std::lock_guard<std::mutex> lock(mutex);
    const auto key = std::make_tuple(n, h, w);
    auto it = cache.find(key);
    if (it != cache.end()) return it->second;
    const int64_t O = weight.size(0), I = weight.size(1), kh = weight.size(2), kw = weight.size(3);
    const int64_t oh = h + 2 * padding - kh + 1, ow = w + 2 * padding - kw + 1;
    dnnl::memory::desc src({n, I, h, w}, dt::bf16, tag::nhwc), dst({n, O, oh, ow}, dt::bf16, tag::nhwc),
        weights_any({O, I, kh, kw}, dt::bf16, tag::any), bias_md({O}, dt::bf16, tag::a);
    dnnl::convolution_forward::desc desc(dnnl::prop_kind::forward_inference, dnnl::algorithm::convolution_direct, src,
                                         weights_any, bias_md, dst, {1, 1}, {padding, padding}, {padding, padding});
    dnnl::post_ops ops;
    ops.append_eltwise(1.f, dnnl::algorithm::eltwise_relu, 0.f, 0.f);
    dnnl::primitive_attr attr;
    attr.set_post_ops(ops);
    attr.set_scratchpad_mode(dnnl::scratchpad_mode::user);
    dnnl::convolution_forward::primitive_desc pd(desc, attr, cpu_engine());
    dnnl::memory user({{O, I, kh, kw}, dt::bf16, tag::ohwi}, cpu_engine(), weight.data_ptr());
    dnnl::memory prepared(pd.weights_desc(), cpu_engine());
    dnnl::stream stream(cpu_engine());
    dnnl::reorder(user, prepared).execute(stream, user, prepared);
    stream.wait();
    return cache.emplace(key, Prepared{dnnl::convolution_forward(pd), prepared, src, dst, bias_md, pd.scratchpad_desc()})
        .first->second;
  }
};

FusedConvRelu::FusedConvRelu(const torch::Tensor& weight, const torch::Tensor& bias, int64_t padding)
    : impl_(new Impl) {
  if (weight.dim() != 4 || weight.scalar_type() != torch::kBFloat16 || bias.scalar_type() != torch::kBFloat16)
    throw std::invalid_argument("FusedConvRelu takes a bf16 [O, I, kh, kw] weight and a bf16 bias");
  impl_->weight = weight.detach().contiguous(at::MemoryFormat::ChannelsLast);
  impl_->bias = bias.detach().contiguous();
  impl_->padding = padding;
}

FusedConvRelu::~FusedConvRelu() = default;

bool FusedConvRelu::available() { return true; }

torch::Tensor FusedConvRelu::operator()(const torch::Tensor& x) const {
  if (x.dim() != 4 || !x.is_cpu() || x.scalar_type() != torch::kBFloat16 ||
      !x.is_contiguous(at::MemoryFormat::ChannelsLast) || x.size(1) != impl_->weight.size(1))
    throw std::invalid_argument("FusedConvRelu needs a bf16 channels-last CPU input with the weight's input channels");
  const auto& p = impl_->prepare(x.size(0), x.size(2), x.size(3));
  const auto dims = p.dst.dims();
  auto y = torch::empty({dims[0], dims[1], dims[2], dims[3]}, x.options().memory_format(at::MemoryFormat::ChannelsLast));
  dnnl::memory src(p.src, cpu_engine(), x.data_ptr()), dst(p.dst, cpu_engine(), y.data_ptr()),
      bias(p.bias, cpu_engine(), impl_->bias.data_ptr());
  // The scratchpad from LibTorch's allocator, as ATen's own oneDNN calls do,
  // instead of one persistent buffer per primitive.
  auto scratch = torch::empty({static_cast<int64_t>(p.scratchpad.get_size())}, x.options().dtype(torch::kUInt8));
  dnnl::memory pad(p.scratchpad, cpu_engine(), scratch.data_ptr());
  dnnl::stream stream(cpu_engine());
  p.conv.execute(stream, {{DNNL_ARG_SRC, src},
                          {DNNL_ARG_WEIGHTS, p.weights},
                          {DNNL_ARG_BIAS, bias},
                          {DNNL_ARG_DST, dst},
                          {DNNL_ARG_SCRATCHPAD, pad}});
  stream.wait();
  return y;
}

#else

struct FusedConvRelu::Impl {};
FusedConvRelu::FusedConvRelu(const torch::Tensor&, const torch::Tensor&, int64_t) {
  throw std::logic_error("FusedConvRelu: this build has no shared oneDNN (see src/model/CMakeLists.txt)");
}
FusedConvRelu::~FusedConvRelu() = default;
bool FusedConvRelu::available() { return false; }
torch::Tensor FusedConvRelu::operator()(const torch::Tensor&) const {
  throw std::logic_error("FusedConvRelu: not available in this build");
}

#endif

}  // namespace hsure::model
