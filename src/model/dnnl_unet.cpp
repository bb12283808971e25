#include "model/dnnl_unet.h"

#include "model/precision.h"
#include "util/error.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <tuple>
#include <unordered_map>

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

bool is_reference(const char* impl) { return std::string(impl).rfind("ref", 0) == 0; }

enum class Post { None, Relu, SumRelu };

// One convolution primitive for one input size, its weights reordered once.
struct Conv {
  dnnl::convolution_forward prim;
  dnnl::memory::desc src, dst, bias, scratchpad;
  dnnl::memory weights;
  torch::Tensor bias_storage;
  bool reference = false;
};

// One layer's weights in each layout oneDNN chose for it, reordered once:
// the layout rarely changes with the input size, the weights would otherwise
// be held once per size.
using WeightCache = std::vector<dnnl::memory>;

dt dnnl_type(torch::ScalarType type) { return type == torch::kBFloat16 ? dt::bf16 : dt::f32; }

// c [m, n] float32 += a [m, k] b [k, n], a and b both bf16 or both float32, all contiguous.
void add_product(const torch::Tensor& a, const torch::Tensor& b, const torch::Tensor& c) {
  const int64_t m = a.size(0), k = a.size(1), n = b.size(1);
  const auto type = dnnl_type(a.scalar_type());
  const dnnl::memory::desc ad({m, k}, type, tag::ab), bd({k, n}, type, tag::ab), cd({m, n}, dt::f32, tag::ab);
  dnnl::post_ops ops;
  ops.append_sum(1.f);
  dnnl::primitive_attr attr;
  attr.set_post_ops(ops);
  const dnnl::matmul::primitive_desc pd(dnnl::matmul::desc(ad, bd, cd), attr, cpu_engine());
  dnnl::stream stream(cpu_engine());
  dnnl::matmul(pd).execute(stream, {{DNNL_ARG_SRC, dnnl::memory(ad, cpu_engine(), a.data_ptr())},
                                    {DNNL_ARG_WEIGHTS, dnnl::memory(bd, cpu_engine(), b.data_ptr())},
                                    {DNNL_ARG_DST, dnnl::memory(cd, cpu_engine(), c.data_ptr())}});
  stream.wait();
}

// Zero padding before and after (rows, columns); the output has the input's size.
struct Padding {
  dnnl::memory::dims before, after;
};
Padding same_padding(int64_t k) { return {{k / 2, k / 2}, {k / 2, k / 2}}; }

// The activations' element type and memory layouts of a plan: src for the
// input of a convolution, dst for its output (any: oneDNN's choice).
struct Layout {
  dt type;
  tag src, dst;
};

// A kh x kw convolution (stride 1); weights and bias of the layout's type.
Conv make_conv(const FoldedConv& f, WeightCache& cache, int64_t n, int64_t h, int64_t w, Post post, dt dst_type,
               const Padding& padding, const Layout& layout) {
  const int64_t O = f.w.size(0), I = f.w.size(1), kh = f.w.size(2), kw = f.w.size(3);
  Conv c;
  c.src = dnnl::memory::desc({n, I, h, w}, layout.type, layout.src);
  c.dst = dnnl::memory::desc({n, O, h, w}, dst_type, layout.dst);
  const dnnl::memory::desc weights_any({O, I, kh, kw}, layout.type, tag::any);
  dnnl::post_ops ops;
  if (post == Post::SumRelu) ops.append_sum(1.f);
  if (post != Post::None) ops.append_eltwise(1.f, dnnl::algorithm::eltwise_relu, 0.f, 0.f);
  dnnl::primitive_attr attr;
  attr.set_post_ops(ops);
  attr.set_scratchpad_mode(dnnl::scratchpad_mode::user);
  const auto kind = dnnl::prop_kind::forward_inference;
  const auto alg = dnnl::algorithm::convolution_direct;
  const dnnl::memory::dims strides{1, 1};
  if (f.b.defined()) {
    c.bias = dnnl::memory::desc({O}, layout.type, tag::a);
    c.bias_storage = f.b.contiguous();
  }
  const auto desc = f.b.defined() ? dnnl::convolution_forward::desc(kind, alg, c.src, weights_any, c.bias, c.dst,
                                                                    strides, padding.before, padding.after)
                                  : dnnl::convolution_forward::desc(kind, alg, c.src, weights_any, c.dst, strides,
                                                                    padding.before, padding.after);
  const dnnl::convolution_forward::primitive_desc pd(desc, attr, cpu_engine());
  c.reference = is_reference(pd.impl_info_str());
  for (const auto& m : cache)
    if (m.get_desc() == pd.weights_desc()) c.weights = m;
  if (!c.weights) {
    // Read in whatever layout the weight has (a view of InferenceUNet's, a
    // slice of one), so that no copy of it is made first.
    const auto strides = f.w.strides();
    dnnl::memory user({{O, I, kh, kw}, layout.type, dnnl::memory::dims(strides.begin(), strides.end())}, cpu_engine(),
                      f.w.data_ptr());
    c.weights = dnnl::memory(pd.weights_desc(), cpu_engine());
    dnnl::stream stream(cpu_engine());
    dnnl::reorder(user, c.weights).execute(stream, user, c.weights);
    stream.wait();
    cache.push_back(c.weights);
  }
  c.scratchpad = pd.scratchpad_desc();
  if (layout.src == tag::any) c.src = pd.src_desc();
  if (layout.dst == tag::any) c.dst = pd.dst_desc();
  c.prim = dnnl::convolution_forward(pd);
  return c;
}

// The activations of one pass (in the plan's layout): per level k the skip s; the
// bottleneck's two outputs; and two buffers sized for the largest level,
// stage[0] and stage[1], that hold everything else: the encoder's first
// convolutions write to stage[e], e = (depth - 1) % 2, which the last pass's
// head read, and the poolings to stage[1 - e]; each decoder stage writes
// its sub-pixel outputs to the one its input is not in and interleaves them
// into the other (DnnlUNet::forward says which writes follow).
// A destination is then memory just read, still in the cache, where a
// buffer of its own would be fetched for the writes (the per-step profile
// of docs/performance.md); the input (zero-padded for bf16) and the float32
// head output.
struct Workspace {
  std::vector<torch::Tensor> s;
  std::array<torch::Tensor, 2> stage;
  torch::Tensor bottleneck_a, bottleneck_y, input, out, scratch;
  torch::Tensor input_blocked;  // float32: the input in the first convolution's layout (Plan::input)
  // The real channels of the last input; the others are kept zero (the
  // padded weights are zero too, but 0 x NaN is not).
  int64_t input_channels = 0;
  bool touched = false;  // every buffer written once (WorkspacePool::reserve)
};

// The workspaces of one shape, shared by all networks of that shape: a pass
// takes a free one (or makes one), so that networks running at the same
// time (forward_concurrently) each have their own and the memory grows only
// with the number running at once.
class WorkspacePool {
 public:
  explicit WorkspacePool(std::function<std::unique_ptr<Workspace>()> make) : make_(std::move(make)) {}
  std::unique_ptr<Workspace> acquire() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!free_.empty()) {
        auto ws = std::move(free_.back());
        free_.pop_back();
        return ws;
      }
    }
    return make_();
  }
  void release(std::unique_ptr<Workspace> ws) {
    std::lock_guard<std::mutex> lock(mutex_);
    free_.push_back(std::move(ws));
  }
  // At least k free workspaces, each with a scratchpad of at least
  // `scratchpad` bytes and every buffer's pages touched (a first touch is a
  // page fault per page, which would otherwise fall on the first pass).
  // Callers on other threads (prepare_concurrently's lanes) each make one
  // at the same time: only the count is taken under the lock.
  void reserve(std::size_t k, size_t scratchpad) {
    std::unique_lock<std::mutex> lock(mutex_);
    while (free_.size() + pending_ < k) {
      ++pending_;
      lock.unlock();
      std::unique_ptr<Workspace> ws;
      try {
        ws = make_();
        touch(*ws, scratchpad);
      } catch (...) {
        lock.lock();
        --pending_;
        throw;
      }
      lock.lock();
      --pending_;
      free_.push_back(std::move(ws));
    }
    for (auto& ws : free_) touch(*ws, scratchpad);
  }

 private:
  static void touch(Workspace& ws, size_t scratchpad) {
    if (ws.scratch.numel() < static_cast<int64_t>(scratchpad))
      ws.scratch = torch::zeros({static_cast<int64_t>(scratchpad)}, torch::kUInt8);
    if (ws.touched) return;
    for (auto& t : ws.s) t.zero_();
    for (auto& t : ws.stage) t.zero_();
    for (auto* t : {&ws.bottleneck_a, &ws.bottleneck_y, &ws.out}) t->zero_();
    ws.touched = true;
  }
  std::mutex mutex_;
  std::size_t pending_ = 0;
  std::vector<std::unique_ptr<Workspace>> free_;
  std::function<std::unique_ptr<Workspace>()> make_;
};

std::shared_ptr<WorkspacePool> shared_pool(const std::string& key,
                                           const std::function<std::unique_ptr<Workspace>()>& make) {
  static std::mutex mutex;
  static std::map<std::string, std::weak_ptr<WorkspacePool>> registry;
  std::lock_guard<std::mutex> lock(mutex);
  auto& slot = registry[key];
  auto pool = slot.lock();
  if (!pool) {
    pool = std::make_shared<WorkspacePool>(make);
    slot = pool;
  }
  return pool;
}

// Both activation layouts of the plans (NHWC, and oneDNN's channel blocks
// nChw8c / nChw16c) are g images [h, w, c] of c-element pixels: NHWC with
// g = n and c the channels, the blocked ones with g = n x channels / block
// and c the block, image b holding channels (b % (channels / c)) c onwards.
// The loops below run on that view.

// The four sub-pixel outputs t_(dy, dx) [g, hl, wl, c] (t_s at t + s q) ->
// a [g, 2 hl, 2 wl, c], a(2y + dy, 2x + dx) = t_(dy, dx)(y, x), plus the bias
// corrections of the border pixels: border [4, 4, channels] float32 by (row
// class, column class), the class of index i in an image of size m being 0
// for i = 0, 3 for i = m - 1 and otherwise 1 (odd) or 2 (even); the inner
// classes 1 and 2 carry no correction and are skipped.
template <typename T>
void shuffle_sub_pixels(const torch::Tensor& t, int64_t q, const torch::Tensor& a, int64_t g, int64_t hl, int64_t wl,
                        int64_t c, int64_t channels, const torch::Tensor& border) {
  const auto* src = static_cast<const T*>(t.data_ptr());
  auto* dst = static_cast<T*>(a.data_ptr());
  const float* fix = border.defined() ? border.data_ptr<float>() : nullptr;
  const int64_t h = 2 * hl, w = 2 * wl, blocks = channels / c;
  auto cls = [](int64_t i, int64_t m) -> int64_t { return i == 0 ? 0 : i == m - 1 ? 3 : (i % 2 ? 1 : 2); };
  at::parallel_for(0, g * h, 1, [&](int64_t begin, int64_t end) {
    for (int64_t r = begin; r < end; ++r) {
      const int64_t b = r / h, y = r % h, dy = y % 2;
      T* row = dst + r * w * c;
      const T* even = src + (2 * dy) * q + ((b * hl + y / 2) * wl) * c;
      const T* odd = even + q;
      for (int64_t x = 0; x < wl; ++x) {
        std::memcpy(row + 2 * x * c, even + x * c, c * sizeof(T));
        std::memcpy(row + (2 * x + 1) * c, odd + x * c, c * sizeof(T));
      }
      if (!fix) continue;
      const float* fix_b = fix + (b % blocks) * c;
      auto correct = [&](T* px, int64_t cy, int64_t cx) {
        const float* f = fix_b + (cy * 4 + cx) * channels;
        for (int64_t k = 0; k < c; ++k) px[k] = static_cast<T>(static_cast<float>(px[k]) + f[k]);
      };
      const int64_t cy = cls(y, h);
      if (cy == 0 || cy == 3) {
        for (int64_t x = 0; x < w; ++x) correct(row + x * c, cy, cls(x, w));
      } else {
        correct(row, cy, 0);
        correct(row + (w - 1) * c, cy, 3);
      }
    }
  });
}

// 2x2 max pooling, s [g, h, w, c] -> p [g, h/2, w/2, c], of ReLU outputs:
// non-negative (or -0, whose bits order below +0 and every positive value),
// so their bf16 or float32 bit patterns order as the signed integers Int of
// their width (int16_t, int32_t) and the maximum is exact in integer lanes.
// A plain loop the compiler vectorises: 0.74 ms for 256 x 256 x 64 bf16
// inside a one-thread pass, where oneDNN 2.6's pooling primitive took
// 1.76 ms (docs/performance.md).
template <typename Int>
void max_pool_relu(const torch::Tensor& s, const torch::Tensor& p, int64_t g, int64_t h, int64_t w, int64_t c) {
  const auto* src = static_cast<const Int*>(s.data_ptr());
  auto* dst = static_cast<Int*>(p.data_ptr());
  const int64_t ho = h / 2, wo = w / 2;
  at::parallel_for(0, g * ho, 1, [&](int64_t begin, int64_t end) {
    for (int64_t r = begin; r < end; ++r) {
      const int64_t b = r / ho, y = r % ho;
      const Int* top = src + (b * h + 2 * y) * w * c;
      const Int* bottom = top + w * c;
      Int* out = dst + r * wo * c;
      for (int64_t x = 0; x < wo; ++x) {
        const Int* __restrict a = top + 2 * x * c;
        const Int* __restrict e = bottom + 2 * x * c;
        Int* __restrict o = out + x * c;
        for (int64_t k = 0; k < c; ++k) o[k] = std::max(std::max(a[k], a[c + k]), std::max(e[k], e[c + k]));
      }
    }
  });
}

}  // namespace

struct DnnlUNet::Impl {
  std::vector<std::array<FoldedConv, 2>> enc;
  std::array<FoldedConv, 2> bottleneck;
  // Decoder stage j: the upsampling merged into the upsampled part of the
  // first convolution, one 2x2 convolution of the low-resolution input per
  // output sub-pixel (dy, dx) (see the constructor); the bias corrections of
  // the border pixels (shuffle_sub_pixels); the skip part of the first
  // convolution and the second convolution.
  // Computed by merge_stage on a stage's first merged plan (under mutex;
  // border[j] defined once it is), sized to the depth first: the plans'
  // weight cache keys by address.
  mutable std::vector<std::array<FoldedConv, 4>> sub_pixel;
  mutable std::vector<torch::Tensor> border;
  // The stage unmerged: the upsampling as a 1x1 convolution per sub-pixel,
  // the 3x3 convolution of its upsampled part (no bias).
  std::vector<std::array<FoldedConv, 4>> up_pixel;
  std::vector<FoldedConv> dec_up;
  SubPixelMerge merge = SubPixelMerge::kAuto;
  std::vector<std::array<FoldedConv, 2>> dec;
  FoldedConv head;
  std::vector<int64_t> widths;  // channels of level k
  int64_t depth = 0, in_channels = 0, out_channels = 0;
  // The activations' type, bf16 or float32; their layout: NHWC (block 0),
  // or for float32 oneDNN's channel blocks of the CPU's vector width (its
  // fast float32 kernels need them: on AVX2 NHWC ran at half their speed,
  // docs/performance.md), block = 8 (AVX2) or 16 (AVX-512) channels.
  torch::ScalarType type = torch::kBFloat16;
  int64_t block = 0;
  // The activations between the layers; the network's input: NHWC for
  // bf16, padded to an even channel count; for float32 NCHW below a block's
  // channels (oneDNN's first-layer kernels read it as it is), otherwise
  // oneDNN's choice, reordered into from NCHW by Plan::input; the head's
  // float32 output: NHWC for bf16, for float32 oneDNN's choice (its only
  // fast kernels for few output channels write them as one padded block),
  // reordered into NCHW by Plan::output.
  tag inner() const { return block == 0 ? tag::nhwc : block == 8 ? tag::nChw8c : tag::nChw16c; }
  tag outer() const { return block == 0 ? tag::nhwc : in_channels < block ? tag::nchw : tag::any; }
  tag head_out() const { return block == 0 ? tag::nhwc : tag::any; }
  // The blocked layouts hold whole blocks: networks with other widths run on ATen.
  bool fits() const {
    return block == 0 || std::all_of(widths.begin(), widths.end(), [&](int64_t c) { return c % block == 0; });
  }
  // A weight in the plan's type, in any layout (make_conv reorders from its
  // strides): InferenceUNet's float32 weights and slices of them are shared,
  // not copied (where its layout is NCHW, float32 without AVX-512, 12
  // width-64 networks touch 1.4 GB less memory in their setup).
  torch::Tensor cast(const torch::Tensor& t) const { return t.detach().to(type); }
  mutable std::map<const FoldedConv*, WeightCache> weight_cache;

  // Whether plans merge decoder stage j for passes of `pixels` output
  // pixels (frames x stage height x width). Merging costs 36 out c in
  // multiply-adds once; unmerged, the stage does in c + 9 c out - 4 in out
  // more per output pixel of every pass (3 c^2 for in = 2 c, out = c).
  // float32 merges where that pays back within two passes of this size:
  // for 256 x 256 frames all stages but the deepest, which would cost the
  // FLOPs of about 12 one-frame passes of it (about 60% of the setup of 12
  // width-64 networks on AVX2, docs/performance.md). bf16 merges every
  // stage (its products run at the bf16 rate: about 40 ms per width-64
  // network on AMX), unless asked otherwise.
  bool merge_pays(int64_t j, int64_t pixels) const {
    if (merge != SubPixelMerge::kAuto) return merge == SubPixelMerge::kAlways;
    if (type == torch::kBFloat16) return true;
    const double c = static_cast<double>(up_pixel[j][0].w.size(0)), in = static_cast<double>(up_pixel[j][0].w.size(1)),
                 out = static_cast<double>(dec_up[j].w.size(0));
    return 36 * out * c * in <= 2 * (in * c + 9 * c * out - 4 * in * out) * static_cast<double>(pixels);
  }

  // Stage j merged (see the constructor for the map): sub_pixel[j] and
  // border[j] from up_pixel[j] and dec_up[j], once.
  void merge_stage(int64_t j) const {
    if (border[j].defined()) return;
    // The upsampling (a 1x1 convolution to the sub-pixels, no activation)
    // followed by the 3x3 convolution of its output is one linear map. The
    // output sub-pixel (dy, dx) of high-resolution pixel (2y + dy, 2x + dx)
    // reads low-resolution rows y - 1 + dy .. y + dy and likewise columns: a
    // 2x2 convolution of the low-resolution input (padding 1 - dy before, dy
    // after), its tap (ly, lx) the sum over the 3x3 taps (ty, tx) landing
    // there of W_dec(ty, tx) W_up(sub-pixel of the row and column read).
    // 8 c^2 instead of 11 c^2 multiply-adds per output pixel, and no
    // upsampled image, for 32 c^2 weights instead of 17 c^2 (10 MB more per
    // width-64 network). The products of the plan's weights (bf16 or
    // float32) summed in float32 on oneDNN's matmul (36 out c in
    // multiply-adds per stage, 72 c^3 for in = 2 c, out = c; in bf16 on AMX
    // about 40 ms per width-64 network in all, where ATen's float32 mm took
    // 4.4 s), rounded to bf16 once for the bf16 plan.
    const auto f32 = torch::kFloat32;
    const int64_t c = up_pixel[j][0].w.size(0), in = up_pixel[j][0].w.size(1), out = dec_up[j].w.size(0);
    std::vector<torch::Tensor> ws, bs;
    for (const auto& f : up_pixel[j]) {
      ws.push_back(f.w.reshape({c, in}));
      bs.push_back(f.b);
    }
    const auto w_up = torch::stack(ws, 1);                                   // [c, 4, in]: channel o * 4 + dy * 2 + dx
    const auto b_up = torch::stack(bs, 1).contiguous();                      // [o, sub-pixel]
    const auto w_dec_taps = dec_up[j].w.permute({2, 3, 0, 1}).contiguous();  // [ty][tx] -> [out, c]
    // Each tap's product with all four sub-pixels' upsampling weights in one
    // matmul, [out, c] x [c, 4 in] (column block s: sub-pixel s): 9 products
    // per stage instead of 36 of a quarter the size.
    const auto w_up_all = w_up.reshape({c, 4 * in}).contiguous();
    auto tap_products = torch::zeros({9, out, 4 * in}, f32);
    for (int64_t t = 0; t < 9; ++t) add_product(w_dec_taps[t / 3][t % 3], w_up_all, tap_products[t]);
    auto floor_div = [](int64_t a) { return a >= 0 ? a / 2 : -((1 - a) / 2); };
    // The upsampling's bias through the 3x3 convolution: where all taps fall
    // inside the image, a constant per sub-pixel, added by the 2x2
    // convolutions; the taps falling into the zero padding of the border
    // pixels are corrected in shuffle_sub_pixels. The bias map of a 4 x 4
    // image holds every class of pixel there, so it is exact for any even
    // image size.
    auto tap_bias = torch::zeros({3, 3, out, 4}, f32);  // W_dec(ty, tx) b_up(sub-pixel)
    for (int64_t t = 0; t < 9; ++t) add_product(w_dec_taps[t / 3][t % 3], b_up, tap_bias[t / 3][t % 3]);
    auto bias_map = torch::zeros({4, 4, out}, f32);
    for (int64_t y = 0; y < 4; ++y)
      for (int64_t x = 0; x < 4; ++x)
        for (int64_t t = 0; t < 9; ++t) {
          const int64_t yy = y + t / 3 - 1, xx = x + t % 3 - 1;
          if (yy >= 0 && yy < 4 && xx >= 0 && xx < 4)
            bias_map[y][x] += tap_bias[t / 3][t % 3].select(1, (yy % 2) * 2 + xx % 2);
        }
    auto& sub = sub_pixel[j];
    auto border = torch::zeros({4, 4, out}, f32);
    for (int64_t sp = 0; sp < 4; ++sp) {
      const int64_t dy = sp / 2, dx = sp % 2;
      auto k = torch::zeros({2, 2, out, in}, f32);
      for (int64_t ty = -1; ty <= 1; ++ty)
        for (int64_t tx = -1; tx <= 1; ++tx) {
          const int64_t ly = floor_div(dy + ty) + 1 - dy, lx = floor_div(dx + tx) + 1 - dx;
          const int64_t sub_read = ((dy + ty + 2) % 2) * 2 + (dx + tx + 2) % 2;
          k[ly][lx] += tap_products[(ty + 1) * 3 + tx + 1].narrow(1, sub_read * in, in);
        }
      // This sub-pixel's pixels have row class 2 - dy inside the image and
      // 0 (dy = 0) or 3 (dy = 1) on its border; likewise the columns.
      const int64_t inner_y = 2 - dy, inner_x = 2 - dx, edge_y = 3 * dy, edge_x = 3 * dx;
      const auto inner = bias_map[inner_y][inner_x];
      sub[sp] = {cast(k.permute({2, 3, 0, 1})), cast(inner)};
      for (int64_t cy : {edge_y, inner_y})
        for (int64_t cx : {edge_x, inner_x})
          if (cy != inner_y || cx != inner_x) border[cy][cx] = bias_map[cy][cx] - inner;
    }
    this->border[j] = border.contiguous();
  }

  struct Plan {
    std::vector<std::array<Conv, 2>> enc;
    std::array<Conv, 2> bottleneck;
    std::vector<std::array<Conv, 4>> sub_pixel;  // merged: 2x2; unmerged: the 1x1 upsampling
    std::vector<bool> merged;
    std::vector<Conv> dec_up;  // unmerged stages only
    std::vector<std::array<Conv, 2>> dec;
    Conv head;
    // float32: the NCHW input into the first convolution's layout, where
    // that is not NCHW; the head's output into the NCHW result.
    std::optional<dnnl::reorder> input, output;
    dnnl::memory::desc source, result;
    std::shared_ptr<WorkspacePool> workspaces;
    size_t scratchpad = 0;
    bool reference = false;
  };
  mutable std::mutex mutex;
  // Keyed also by the calling thread's OpenMP thread count: oneDNN fixes a
  // primitive's work split when it is created.
  mutable std::map<std::tuple<int64_t, int64_t, int64_t, int>, std::unique_ptr<Plan>> plans;

  // The plan of this input size for the calling thread's thread count,
  // built on first use; oneDNN's failures become our error.
  const Plan& plan(int64_t n, int64_t h, int64_t w) const {
    try {
      return build_plan(n, h, w);
    } catch (const dnnl::error& e) {
      throw Error(std::string("oneDNN could not build the ") + (type == torch::kBFloat16 ? "bf16" : "float32") +
                  " network for this input size: " + e.what());
    }
  }

  const Plan& build_plan(int64_t n, int64_t h, int64_t w) const {
    std::lock_guard<std::mutex> lock(mutex);
    auto& slot = plans[std::make_tuple(n, h, w, at::get_num_threads())];
    if (slot) return *slot;
    auto p = std::make_unique<Plan>();
    auto note = [&](bool reference, const dnnl::memory::desc& scratchpad) {
      p->reference = p->reference || reference;
      p->scratchpad = std::max(p->scratchpad, scratchpad.get_size());
    };
    if (!fits()) {
      p->reference = true;
      slot = std::move(p);
      return *slot;
    }
    const dt act = dnnl_type(type);
    const Layout between{act, inner(), inner()}, first{act, outer(), inner()}, last{act, inner(), head_out()};
    auto padded = [&](const FoldedConv& f, int64_t hk, int64_t wk, Post post, dt type, const Padding& padding,
                      const Layout& layout) {
      auto c = make_conv(f, weight_cache[&f], n, hk, wk, post, type, padding, layout);
      note(c.reference, c.scratchpad);
      return c;
    };
    auto conv = [&](const FoldedConv& f, int64_t hk, int64_t wk, Post post, dt type, const Layout& layout) {
      return padded(f, hk, wk, post, type, same_padding(f.w.size(2)), layout);
    };
    for (int64_t k = 0; k < depth; ++k) {
      const int64_t hk = h >> k, wk = w >> k;
      p->enc.push_back({conv(enc[k][0], hk, wk, Post::Relu, act, k == 0 ? first : between),
                        conv(enc[k][1], hk, wk, Post::Relu, act, between)});
    }
    const int64_t hb = h >> depth, wb = w >> depth;
    p->bottleneck = {conv(bottleneck[0], hb, wb, Post::Relu, act, between),
                     conv(bottleneck[1], hb, wb, Post::Relu, act, between)};
    for (int64_t j = 0; j < depth; ++j) {
      const int64_t k = depth - 1 - j, hk = h >> k, wk = w >> k;
      std::array<Conv, 4> sub;
      const bool merge_here = merge_pays(j, n * hk * wk);
      if (merge_here) merge_stage(j);
      for (int64_t sp = 0; sp < 4; ++sp) {
        const int64_t dy = sp / 2, dx = sp % 2;
        sub[sp] = merge_here
                      ? padded(sub_pixel[j][sp], hk / 2, wk / 2, Post::None, act, {{1 - dy, 1 - dx}, {dy, dx}}, between)
                      : conv(up_pixel[j][sp], hk / 2, wk / 2, Post::None, act, between);
      }
      p->sub_pixel.push_back(std::move(sub));
      p->merged.push_back(merge_here);
      p->dec_up.push_back(merge_here ? Conv() : conv(dec_up[j], hk, wk, Post::None, act, between));
      // The skip part sums onto the sub-pixel outputs shuffled into its output.
      p->dec.push_back(
          {conv(dec[j][0], hk, wk, Post::SumRelu, act, between), conv(dec[j][1], hk, wk, Post::Relu, act, between)});
    }
    p->head = conv(head, h, w, Post::None, dt::f32, last);
    if (block > 0) {
      p->source = dnnl::memory::desc({n, in_channels, h, w}, act, tag::nchw);
      if (p->enc[0][0].src != p->source)
        p->input =
            dnnl::reorder(dnnl::reorder::primitive_desc(cpu_engine(), p->source, cpu_engine(), p->enc[0][0].src));
      p->result = dnnl::memory::desc({n, out_channels, h, w}, dt::f32, tag::nchw);
      p->output = dnnl::reorder(dnnl::reorder::primitive_desc(cpu_engine(), p->head.dst, cpu_engine(), p->result));
    }
    const int64_t out_size = static_cast<int64_t>(p->head.dst.get_size() / sizeof(float));
    const int64_t input_blocked_size = p->input ? static_cast<int64_t>(p->enc[0][0].src.get_size() / sizeof(float)) : 0;
    std::string key = std::string(type == torch::kBFloat16 ? "bf16:" : "f32:") + std::to_string(block) + ":" +
                      std::to_string(n) + "x" + std::to_string(h) + "x" + std::to_string(w) + ":" +
                      std::to_string(in_channels) + ":" + std::to_string(out_channels);
    for (const auto c : widths) key += ":" + std::to_string(c);
    key += ":" + std::to_string(bottleneck[1].w.size(0));
    const std::vector<int64_t> widths_k = widths;
    const int64_t bottleneck_in = bottleneck[0].w.size(0), bottleneck_out = bottleneck[1].w.size(0);
    const int64_t in_c = in_channels, out_c = out_channels, levels = depth;
    const bool nhwc = block == 0;
    const auto scalar = type;
    p->workspaces = shared_pool(key, [=] {
      auto ws = std::make_unique<Workspace>();
      // Every buffer but the input and output holds whole blocks: as many
      // elements as in NHWC.
      const auto act = torch::TensorOptions().dtype(scalar);
      int64_t stage_size = 0;
      for (int64_t k = 0; k < levels; ++k) {
        const std::vector<int64_t> shape{n, h >> k, w >> k, widths_k[k]};
        ws->s.push_back(torch::empty(shape, act));
        stage_size = std::max(stage_size, n * (h >> k) * (w >> k) * widths_k[k]);
      }
      ws->bottleneck_a = torch::empty({n, hb, wb, bottleneck_in}, act);
      ws->bottleneck_y = torch::empty({n, hb, wb, bottleneck_out}, act);
      for (auto& b : ws->stage) b = torch::empty({stage_size}, act);
      ws->input = nhwc ? torch::zeros({n, h, w, in_c}, act) : torch::zeros({n, in_c, h, w}, act);
      if (input_blocked_size > 0) ws->input_blocked = torch::zeros({input_blocked_size}, act);
      ws->out = nhwc ? torch::empty({n, h, w, out_c}, torch::kFloat32) : torch::empty({out_size}, torch::kFloat32);
      return ws;
    });
    slot = std::move(p);
    return *slot;
  }
};

DnnlUNet::DnnlUNet(const FoldedUNetWeights& weights, torch::ScalarType type, SubPixelMerge merge) : impl_(new Impl) {
  auto& m = *impl_;
  if (type != torch::kBFloat16 && type != torch::kFloat32) throw Error("DnnlUNet: the plan is bf16 or float32");
  m.type = type;
  m.block = type == torch::kBFloat16 ? 0 : cpu_has_avx512() ? 16 : 8;
  m.depth = static_cast<int64_t>(weights.enc.size());
  if (m.depth == 0 || weights.dec.size() != weights.enc.size() || weights.up.size() != weights.enc.size())
    throw Error("DnnlUNet: the encoder, upsampling and decoder lists must have the network's depth");
  auto cast = [&m](const torch::Tensor& t) { return m.cast(t); };
  auto copy = [&](const FoldedConv& f) { return FoldedConv{cast(f.w), f.b.defined() ? cast(f.b) : torch::Tensor()}; };
  for (const auto& b : weights.enc) {
    m.enc.push_back({copy(b[0]), copy(b[1])});
    m.widths.push_back(b[1].w.size(0));
  }
  m.bottleneck = {copy(weights.bottleneck[0]), copy(weights.bottleneck[1])};
  for (std::size_t j = 0; j < weights.up.size(); ++j) {
    const auto& u = weights.up[j];
    const int64_t c = u.w.size(0) / 4, in = u.w.size(1);
    const auto& d = weights.dec[j];
    const int64_t skip = m.widths[m.depth - 1 - j], out = d[0].w.size(0);
    if (d[0].w.size(1) != skip + c || out != skip)
      throw Error("DnnlUNet: decoder stage " + std::to_string(j) +
                  " does not read the skip and the upsampled channels into the skip's width");
    // Unmerged: the upsampling as one 1x1 convolution per sub-pixel (its
    // output channels o * 4 + sub-pixel), then the 3x3 convolution of the
    // upsampled part; merged (merge_stage) from these on first use.
    const auto w_up = cast(u.w.reshape({c, 4, in, 1, 1}).contiguous());
    const auto b_up = cast(u.b.reshape({c, 4}).contiguous());
    std::array<FoldedConv, 4> up;
    for (int64_t sp = 0; sp < 4; ++sp)
      up[sp] = {cast(w_up.select(1, sp).contiguous()), cast(b_up.select(1, sp).contiguous())};
    m.up_pixel.push_back(std::move(up));
    m.dec_up.push_back({cast(d[0].w.narrow(1, skip, c)), torch::Tensor()});
    m.dec.push_back({FoldedConv{cast(d[0].w.narrow(1, 0, skip)), cast(d[0].b)}, copy(d[1])});
  }
  m.sub_pixel.resize(m.depth);
  m.border.resize(m.depth);
  m.merge = merge;
  if (merge == SubPixelMerge::kAlways || (merge == SubPixelMerge::kAuto && type == torch::kBFloat16))
    for (int64_t j = 0; j < m.depth; ++j) m.merge_stage(j);
  m.head = copy(weights.head);
  // The first convolution reads the real channels, for bf16 padded to an
  // even count: bf16 pairs are what AMX multiplies, and with 2 channels for
  // 1 oneDNN runs it 1.6x faster than with the 8 that InferenceUNet pads to
  // for ATen (0.86 against 1.40 ms at 256 x 256 on one core).
  {
    auto& first = m.enc[0][0].w;
    if (weights.in_channels > first.size(1))
      throw Error("DnnlUNet: in_channels exceeds the first convolution's input channels");
    const int64_t real = weights.in_channels > 0 ? weights.in_channels : first.size(1);
    const int64_t even = type == torch::kBFloat16 ? std::max<int64_t>(2, (real + 1) / 2 * 2) : real;
    if (even != first.size(1)) {
      auto w = torch::zeros({first.size(0), even, first.size(2), first.size(3)}, first.options());
      const int64_t kept = std::min(even, first.size(1));
      w.narrow(1, 0, kept).copy_(first.narrow(1, 0, kept));
      first = w.contiguous(at::MemoryFormat::ChannelsLast);
    }
  }
  m.in_channels = m.enc[0][0].w.size(1);
  m.out_channels = m.head.w.size(0);
}

DnnlUNet::~DnnlUNet() = default;

bool DnnlUNet::fits() const { return impl_->fits(); }

bool DnnlUNet::available(torch::ScalarType type) {
  // oneDNN has bf16 kernels only on CPUs with AVX-512 (natively with
  // AVX-512-BF16 or AMX); on AVX2-only CPUs it cannot create the plan's bf16
  // convolutions and matmul, or only as reference kernels. Asked once per type.
  auto probe = [](torch::ScalarType t) {
    try {
      const dt type = dnnl_type(t);
      const tag layout = t == torch::kBFloat16 ? tag::nhwc : cpu_has_avx512() ? tag::nChw16c : tag::nChw8c;
      const dnnl::memory::desc src({1, 16, 8, 8}, type, layout), dst({1, 16, 8, 8}, type, layout),
          weights({16, 16, 3, 3}, type, tag::any);
      const dnnl::convolution_forward::primitive_desc conv(
          dnnl::convolution_forward::desc(dnnl::prop_kind::forward_inference, dnnl::algorithm::convolution_direct, src,
                                          weights, dst, {1, 1}, {1, 1}, {1, 1}),
          cpu_engine());
      const dnnl::memory::desc a({16, 16}, type, tag::ab), c({16, 16}, dt::f32, tag::ab);
      const dnnl::matmul::primitive_desc product(dnnl::matmul::desc(a, a, c), cpu_engine());
      return !is_reference(conv.impl_info_str()) && !is_reference(product.impl_info_str());
    } catch (const dnnl::error&) {
      return false;
    }
  };
  if (type == torch::kBFloat16) {
    static const bool bf16 = probe(torch::kBFloat16);
    return bf16;
  }
  if (type == torch::kFloat32) {
    static const bool f32 = probe(torch::kFloat32);
    return f32;
  }
  return false;
}

torch::Tensor DnnlUNet::forward(const torch::Tensor& x, std::vector<PassStep>* profile) const {
  const auto& m = *impl_;
  const int64_t mult = int64_t(1) << m.depth;
  if (x.dim() != 4 || !x.is_cpu() || x.scalar_type() != torch::kFloat32 || x.size(1) > m.in_channels ||
      x.size(2) % mult || x.size(3) % mult)
    throw Error("DnnlUNet needs a float32 CPU input [N, C, H, W] with H and W multiples of " + std::to_string(mult) +
                " and at most " + std::to_string(m.in_channels) + " channels");
  const int64_t n = x.size(0), h = x.size(2), w = x.size(3);
  const Impl::Plan* plan = &m.plan(n, h, w);
  if (plan->reference) return {};
  auto& pool = *plan->workspaces;
  std::unique_ptr<Workspace> lease = pool.acquire();
  struct Release {
    WorkspacePool& pool;
    std::unique_ptr<Workspace>& ws;
    ~Release() { pool.release(std::move(ws)); }
  } release{pool, lease};
  auto& ws = *lease;
  if (ws.scratch.numel() < static_cast<int64_t>(plan->scratchpad))
    ws.scratch = torch::empty({static_cast<int64_t>(plan->scratchpad)}, torch::kUInt8);
  auto& engine = cpu_engine();
  dnnl::stream stream(engine);
  auto t0 = std::chrono::steady_clock::now();
  auto step = [&](const char* name, int64_t level) {
    if (!profile) return;
    stream.wait();
    const auto t = std::chrono::steady_clock::now();
    profile->push_back({name, level, std::chrono::duration<double>(t - t0).count()});
    t0 = t;
  };
  if (ws.input_channels != x.size(1)) {
    ws.input.zero_();
    ws.input_channels = x.size(1);
  }
  if (m.block == 0)
    ws.input.narrow(3, 0, x.size(1)).copy_(x.permute({0, 2, 3, 1}));
  else
    ws.input.narrow(1, 0, x.size(1)).copy_(x);
  const torch::Tensor* in = &ws.input;
  if (plan->input) {
    dnnl::memory from(plan->source, engine, ws.input.data_ptr()),
        to(plan->enc[0][0].src, engine, ws.input_blocked.data_ptr());
    plan->input->execute(stream, from, to);
    in = &ws.input_blocked;
  }
  step("input", 0);
  auto run = [&](const Conv& c, const torch::Tensor& src, const torch::Tensor& dst) {
    std::unordered_map<int, dnnl::memory> args{
        {DNNL_ARG_SRC, dnnl::memory(c.src, engine, src.data_ptr())},
        {DNNL_ARG_WEIGHTS, c.weights},
        {DNNL_ARG_DST, dnnl::memory(c.dst, engine, dst.data_ptr())},
        {DNNL_ARG_SCRATCHPAD, dnnl::memory(c.scratchpad, engine, ws.scratch.data_ptr())}};
    if (c.bias_storage.defined()) args.emplace(DNNL_ARG_BIAS, dnnl::memory(c.bias, engine, c.bias_storage.data_ptr()));
    c.prim.execute(stream, args);
  };
  const int64_t e = (m.depth - 1) % 2;
  const torch::Tensor &encoded = ws.stage[e], &pooled = ws.stage[1 - e];
  // The [g, h, w, c] view of level k's activations (see shuffle_sub_pixels).
  auto images = [&](int64_t k) { return m.block == 0 ? n : n * m.widths[k] / m.block; };
  auto pixel = [&](int64_t k) { return m.block == 0 ? m.widths[k] : m.block; };
  const bool bf16 = m.type == torch::kBFloat16;
  for (int64_t k = 0; k < m.depth; ++k) {
    run(plan->enc[k][0], *in, encoded);
    step("enc_a", k);
    run(plan->enc[k][1], encoded, ws.s[k]);
    step("enc_b", k);
    stream.wait();
    if (bf16)
      max_pool_relu<int16_t>(ws.s[k], pooled, images(k), h >> k, w >> k, pixel(k));
    else
      max_pool_relu<int32_t>(ws.s[k], pooled, images(k), h >> k, w >> k, pixel(k));
    step("pool", k);
    in = &pooled;
  }
  run(plan->bottleneck[0], *in, ws.bottleneck_a);
  step("bottleneck_a", m.depth);
  run(plan->bottleneck[1], ws.bottleneck_a, ws.bottleneck_y);
  step("bottleneck_b", m.depth);
  in = &ws.bottleneck_y;
  // Decoder stage j writes its four sub-pixel outputs (one after another)
  // to t, the stage buffer its input is not in, and interleaves them into
  // a, the other one (its input, read by then). Merged: the skip part sums
  // onto a, the second convolution writes t, the stage's output; unmerged:
  // the upsampled part's convolution writes t, the skip part sums onto it,
  // the second convolution writes a, the output.
  const torch::Tensor* spare = &ws.stage[0];
  for (int64_t j = 0; j < m.depth; ++j) {
    const int64_t k = m.depth - 1 - j;
    const int64_t hl = h >> (k + 1), wl = w >> (k + 1), q = n * hl * wl * m.widths[k];
    const torch::Tensor& t = *spare;
    const torch::Tensor& a = spare == &ws.stage[0] ? ws.stage[1] : ws.stage[0];
    const bool merged = plan->merged[j];
    for (int64_t sp = 0; sp < 4; ++sp) run(plan->sub_pixel[j][sp], *in, t.narrow(0, sp * q, q));
    step("sub_pixel", k);
    stream.wait();
    const torch::Tensor border = merged ? m.border[j] : torch::Tensor();
    if (bf16)
      shuffle_sub_pixels<c10::BFloat16>(t, q, a, images(k), hl, wl, pixel(k), m.widths[k], border);
    else
      shuffle_sub_pixels<float>(t, q, a, images(k), hl, wl, pixel(k), m.widths[k], border);
    step("interleave", k);
    const torch::Tensor& sum = merged ? a : t;
    if (!merged) {
      run(plan->dec_up[j], a, t);
      step("dec_up", k);
    }
    run(plan->dec[j][0], ws.s[k], sum);  // sum post-op: adds the skip part onto the upsampled part
    step("dec_a", k);
    const torch::Tensor& out = merged ? t : a;
    run(plan->dec[j][1], sum, out);
    step("dec_b", k);
    in = &out;
    spare = &sum;
  }
  run(plan->head, *in, ws.out);
  stream.wait();
  step("head", 0);
  // A copy: the buffer is the next pass's (contiguous() would alias it for one channel).
  torch::Tensor y;
  if (plan->output) {
    y = torch::empty({n, m.out_channels, h, w}, torch::kFloat32);
    dnnl::memory from(plan->head.dst, engine, ws.out.data_ptr()), to(plan->result, engine, y.data_ptr());
    plan->output->execute(stream, from, to);
    stream.wait();
  } else {
    y = ws.out.permute({0, 3, 1, 2}).clone(at::MemoryFormat::Contiguous);
  }
  step("output", 0);
  return y;
}

bool DnnlUNet::prepare(int64_t n, int64_t h, int64_t w, int workspaces) const {
  auto& m = *impl_;
  const int64_t mult = int64_t(1) << m.depth;
  if (n < 1 || h < mult || w < mult || h % mult || w % mult || workspaces < 1)
    throw Error("DnnlUNet::prepare needs n >= 1, H and W multiples of " + std::to_string(mult) +
                " and at least one workspace");
  const Impl::Plan* plan = &m.plan(n, h, w);
  if (plan->reference) return false;
  plan->workspaces->reserve(static_cast<std::size_t>(workspaces), plan->scratchpad);
  return true;
}

std::vector<bool> DnnlUNet::merged_stages(int64_t n, int64_t h, int64_t w) const { return impl_->plan(n, h, w).merged; }

#else

struct DnnlUNet::Impl {};
DnnlUNet::DnnlUNet(const FoldedUNetWeights&, torch::ScalarType, SubPixelMerge) {
  throw Error("DnnlUNet: this build has no shared oneDNN (see src/model/CMakeLists.txt)");
}
DnnlUNet::~DnnlUNet() = default;
bool DnnlUNet::fits() const { return false; }
bool DnnlUNet::available(torch::ScalarType) { return false; }
torch::Tensor DnnlUNet::forward(const torch::Tensor&, std::vector<PassStep>*) const {
  throw Error("DnnlUNet: not available in this build");
}
bool DnnlUNet::prepare(int64_t, int64_t, int64_t, int) const { throw Error("DnnlUNet: not available in this build"); }
std::vector<bool> DnnlUNet::merged_stages(int64_t, int64_t, int64_t) const {
  throw Error("DnnlUNet: not available in this build");
}

#endif

}  // namespace hsure::model
