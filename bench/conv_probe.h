#pragma once
// The convolutions of one UNet pass and one convolution timed alone as a
// bare oneDNN primitive, shared by infer_bench (the roofline, the sum of
// the plan's convolutions) and pass_profile (each step of a pass against
// the same convolution alone).
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include <immintrin.h>

#ifdef HSURE_HAVE_DNNL
#include <oneapi/dnnl/dnnl.hpp>
#endif

namespace hsure::bench {

// A k x k convolution over hw x hw pixels, zero padding before and after
// (k / 2 each where negative); name and level as model::PassStep names the
// step it belongs to.
struct Layer {
  int64_t ci, co, k, hw, pad_before = -1, pad_after = -1;
  const char* name = "";
  int64_t level = 0;
};

// The convolutions of one forward pass: the network's (the FLOPs the
// article's network has; the decoder's first convolution in two parts, the
// skip's channels and the upsampled ones), or with plan those the oneDNN
// plan runs (model::DnnlUNet: per decoder stage, the upsampling and the
// upsampled part as four 2x2 sub-pixel convolutions at the low resolution,
// padded 1 - dy, 1 - dx before and dy, dx after; timed here with square
// padding, the mixed sub-pixels as (1, 1): the same work); merged[j] false
// (stage j, the deepest first): that stage unmerged, its upsampling as
// four 1x1 convolutions and the upsampled part's 3x3 convolution.
inline std::vector<Layer> unet_layers(int64_t width, int64_t depth, int64_t size, int64_t in, bool plan = false,
                                      const std::vector<bool>& merged = {}) {
  std::vector<Layer> layers;
  int64_t s = size;
  for (int64_t k = 0; k < depth; ++k) {
    const int64_t w = width << k;
    layers.push_back({in, w, 3, s, -1, -1, "enc_a", k});
    layers.push_back({w, w, 3, s, -1, -1, "enc_b", k});
    in = w;
    s /= 2;
  }
  const int64_t wb = width << depth;
  layers.push_back({in, wb, 3, s, -1, -1, "bottleneck_a", depth});
  layers.push_back({wb, wb, 3, s, -1, -1, "bottleneck_b", depth});
  in = wb;
  for (int64_t k = depth - 1; k >= 0; --k) {
    const int64_t w = width << k;
    const std::size_t j = static_cast<std::size_t>(depth - 1 - k);
    const bool merge = plan && (merged.empty() || merged[j]);
    if (merge) {
      for (int64_t d : {0, 1, 1, 1}) layers.push_back({in, w, 2, s, 1 - d, d, "sub_pixel", k});
    } else if (plan) {
      for (int d = 0; d < 4; ++d) layers.push_back({in, in / 2, 1, s, -1, -1, "sub_pixel", k});
    } else {
      // the upsampling, as a 1x1 conv at the low resolution
      layers.push_back({in, 4 * (in / 2), 1, s, -1, -1, "upsampling", k});
    }
    s *= 2;
    layers.push_back({w, w, 3, s, -1, -1, "dec_a", k});
    if (!merge) layers.push_back({in / 2, w, 3, s, -1, -1, plan ? "dec_up" : "dec_a", k});
    layers.push_back({w, w, 3, s, -1, -1, "dec_b", k});
    in = w;
  }
  layers.push_back({in, 4, 1, s, -1, -1, "head", 0});
  return layers;
}

// FLOPs (multiply-adds x 2) of one layer for one frame; of a pass.
inline double layer_flops(const Layer& l) { return 2.0 * l.ci * l.co * l.k * l.k * l.hw * l.hw; }
inline double unet_flops(const std::vector<Layer>& layers) {
  double f = 0;
  for (const auto& l : layers) f += layer_flops(l);
  return f;
}

// The float32 FMA peak of this CPU on `threads` threads: each thread runs
// 12 independent chains of vector FMAs (more than the FMA latency times the
// FMA ports of current cores), all in registers; FLOP/s (2 per lane per
// FMA), the best of 3 runs. AVX-512 (16 lanes) where the CPU has it,
// otherwise AVX2 (8 lanes): what a convolution could reach at most.
// The 12 chains written out: a loop over an array of them is kept in
// registers only where the compiler unrolls it (-O3, not -O2).
#define HSURE_FMA_CHAINS(FMA)                                                                         \
  a0 = FMA(a0, b, c), a1 = FMA(a1, b, c), a2 = FMA(a2, b, c), a3 = FMA(a3, b, c), a4 = FMA(a4, b, c), \
  a5 = FMA(a5, b, c), a6 = FMA(a6, b, c), a7 = FMA(a7, b, c), a8 = FMA(a8, b, c), a9 = FMA(a9, b, c), \
  a10 = FMA(a10, b, c), a11 = FMA(a11, b, c)
__attribute__((target("avx2,fma"))) inline float fma_chains_avx2(int64_t iters) {
  const __m256 b = _mm256_set1_ps(0.999999f), c = _mm256_set1_ps(1e-6f);
  __m256 a0 = _mm256_set1_ps(1), a1 = _mm256_set1_ps(2), a2 = _mm256_set1_ps(3), a3 = _mm256_set1_ps(4),
         a4 = _mm256_set1_ps(5), a5 = _mm256_set1_ps(6), a6 = _mm256_set1_ps(7), a7 = _mm256_set1_ps(8),
         a8 = _mm256_set1_ps(9), a9 = _mm256_set1_ps(10), a10 = _mm256_set1_ps(11), a11 = _mm256_set1_ps(12);
  for (int64_t i = 0; i < iters; ++i) HSURE_FMA_CHAINS(_mm256_fmadd_ps);
  const __m256 sum = _mm256_add_ps(_mm256_add_ps(_mm256_add_ps(_mm256_add_ps(a0, a1), _mm256_add_ps(a2, a3)),
                                                 _mm256_add_ps(_mm256_add_ps(a4, a5), _mm256_add_ps(a6, a7))),
                                   _mm256_add_ps(_mm256_add_ps(a8, a9), _mm256_add_ps(a10, a11)));
  float lanes[8];
  _mm256_storeu_ps(lanes, sum);
  return lanes[0] + lanes[7];
}
__attribute__((target("avx512f"))) inline float fma_chains_avx512(int64_t iters) {
  const __m512 b = _mm512_set1_ps(0.999999f), c = _mm512_set1_ps(1e-6f);
  __m512 a0 = _mm512_set1_ps(1), a1 = _mm512_set1_ps(2), a2 = _mm512_set1_ps(3), a3 = _mm512_set1_ps(4),
         a4 = _mm512_set1_ps(5), a5 = _mm512_set1_ps(6), a6 = _mm512_set1_ps(7), a7 = _mm512_set1_ps(8),
         a8 = _mm512_set1_ps(9), a9 = _mm512_set1_ps(10), a10 = _mm512_set1_ps(11), a11 = _mm512_set1_ps(12);
  for (int64_t i = 0; i < iters; ++i) HSURE_FMA_CHAINS(_mm512_fmadd_ps);
  const __m512 sum = _mm512_add_ps(_mm512_add_ps(_mm512_add_ps(_mm512_add_ps(a0, a1), _mm512_add_ps(a2, a3)),
                                                 _mm512_add_ps(_mm512_add_ps(a4, a5), _mm512_add_ps(a6, a7))),
                                   _mm512_add_ps(_mm512_add_ps(a8, a9), _mm512_add_ps(a10, a11)));
  float lanes[16];
  _mm512_storeu_ps(lanes, sum);
  return lanes[0] + lanes[15];
}
// The bf16 dot-product peak (AVX-512-BF16's vdpbf16ps: 16 lanes, each
// adding two bf16 products to a float32, 4 FLOPs per lane): the bound of a
// bf16 convolution on a CPU without AMX. 24 chains: with 12 the loop was
// latency-bound on AMD Zen 5 (below what a convolution reached there).
#define HSURE_DOT_CHAINS(DOT, n)                                                            \
  a##n##0 = DOT(a##n##0, b, c), a##n##1 = DOT(a##n##1, b, c), a##n##2 = DOT(a##n##2, b, c), \
  a##n##3 = DOT(a##n##3, b, c), a##n##4 = DOT(a##n##4, b, c), a##n##5 = DOT(a##n##5, b, c), \
  a##n##6 = DOT(a##n##6, b, c), a##n##7 = DOT(a##n##7, b, c)
__attribute__((target("avx512f"))) inline __m512 sum8(__m512 x0, __m512 x1, __m512 x2, __m512 x3, __m512 x4, __m512 x5,
                                                      __m512 x6, __m512 x7) {
  return _mm512_add_ps(_mm512_add_ps(_mm512_add_ps(x0, x1), _mm512_add_ps(x2, x3)),
                       _mm512_add_ps(_mm512_add_ps(x4, x5), _mm512_add_ps(x6, x7)));
}
__attribute__((target("avx512f,avx512bf16"))) inline float bf16_dot_chains(int64_t iters) {
  const __m512bh b = (__m512bh)_mm512_set1_epi16(0x3f80), c = (__m512bh)_mm512_set1_epi16(0x3380);  // 1, 6e-8
  // Distinct starting values, or the compiler merges the identical chains.
#define HSURE_START(n)                                                                            \
  a##n##0 = _mm512_set1_ps(n##0), a##n##1 = _mm512_set1_ps(n##1), a##n##2 = _mm512_set1_ps(n##2), \
  a##n##3 = _mm512_set1_ps(n##3), a##n##4 = _mm512_set1_ps(n##4), a##n##5 = _mm512_set1_ps(n##5), \
  a##n##6 = _mm512_set1_ps(n##6), a##n##7 = _mm512_set1_ps(n##7)
  __m512 HSURE_START(1), HSURE_START(2), HSURE_START(3);
#undef HSURE_START
  for (int64_t i = 0; i < iters / 2; ++i) {
    HSURE_DOT_CHAINS(_mm512_dpbf16_ps, 1);
    HSURE_DOT_CHAINS(_mm512_dpbf16_ps, 2);
    HSURE_DOT_CHAINS(_mm512_dpbf16_ps, 3);
  }
  const __m512 sum = _mm512_add_ps(
      _mm512_add_ps(sum8(a10, a11, a12, a13, a14, a15, a16, a17), sum8(a20, a21, a22, a23, a24, a25, a26, a27)),
      sum8(a30, a31, a32, a33, a34, a35, a36, a37));
  float lanes[16];
  _mm512_storeu_ps(lanes, sum);
  return lanes[0] + lanes[15];
}
#undef HSURE_DOT_CHAINS
#undef HSURE_FMA_CHAINS
// FLOP/s of `chains(iters)` (12 x iters operations of `flops_per_op` each) on
// `threads` threads, the best of 3 runs.
template <typename Chains>
double register_peak_flops(int threads, double flops_per_op, Chains chains) {
  const int64_t iters = 20'000'000;
  double best = 0;
  for (int run = 0; run < 3; ++run) {
    std::vector<float> sink(threads);
    std::vector<std::thread> pool;
    const auto t0 = std::chrono::steady_clock::now();
    for (int t = 0; t < threads; ++t) pool.emplace_back([&, t] { sink[t] = chains(iters); });
    for (auto& th : pool) th.join();
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    volatile float keep = sink[0];
    (void)keep;
    best = std::max(best, threads * iters * 12 * flops_per_op / s);
  }
  return best;
}
inline double fma_peak_flops(int threads, bool avx512) {
  return avx512 ? register_peak_flops(threads, 16 * 2, fma_chains_avx512)
                : register_peak_flops(threads, 8 * 2, fma_chains_avx2);
}
// 0 where the CPU lacks AVX-512-BF16.
inline double bf16_dot_peak_flops(int threads) {
  return __builtin_cpu_supports("avx512bf16") ? register_peak_flops(threads, 16 * 4, bf16_dot_chains) : 0.0;
}

#ifdef HSURE_HAVE_DNNL
// One convolution as a bare oneDNN primitive (no post-op: ReLU as one costs
// nothing measurable, docs/performance.md) on
// b frames: random data in buffers allocated once, weights reordered once,
// nothing else in the loop; the times of `repeats` runs after a warm-up,
// sorted. With cold_weights, each run takes the next of enough copies of
// the weights (together over 512 MB) that they come from memory, as in a
// pass of twelve networks.
inline std::vector<double> dnnl_conv_times(int64_t b, const Layer& l, int repeats, bool cold_weights = false,
                                           dnnl::memory::data_type type = dnnl::memory::data_type::bf16,
                                           dnnl::memory::format_tag layout = dnnl::memory::format_tag::nhwc) {
  using dt = dnnl::memory::data_type;
  using tag = dnnl::memory::format_tag;
  dnnl::engine engine(dnnl::engine::kind::cpu, 0);
  dnnl::stream stream(engine);
  const int64_t before = l.pad_before < 0 ? l.k / 2 : l.pad_before;
  const int64_t after = l.pad_after < 0 ? l.k / 2 : l.pad_after;
  const auto scalar = type == dt::f32 ? torch::kFloat32 : torch::kBFloat16;
  const dnnl::memory::desc src({b, l.ci, l.hw, l.hw}, type, layout), dst({b, l.co, l.hw, l.hw}, type, layout),
      weights({l.co, l.ci, l.k, l.k}, type, tag::any);
  const dnnl::convolution_forward::desc desc(dnnl::prop_kind::forward_inference, dnnl::algorithm::convolution_direct,
                                             src, weights, dst, {1, 1}, {before, before}, {after, after});
  const dnnl::convolution_forward::primitive_desc pd(desc, engine);
  const auto x = torch::rand({b, l.hw, l.hw, l.ci}).to(scalar);
  const auto w = (torch::rand({l.co, l.k, l.k, l.ci}) - 0.5).to(scalar);
  auto y = torch::empty({b, l.hw, l.hw, l.co}, scalar);
  dnnl::memory ms(src, engine, x.data_ptr()), md(dst, engine, y.data_ptr()), mw(pd.weights_desc(), engine),
      user({{l.co, l.ci, l.k, l.k}, type, tag::ohwi}, engine, w.data_ptr());
  dnnl::reorder(user, mw).execute(stream, user, mw);
  std::vector<dnnl::memory> copies{mw};
  const std::size_t bytes = pd.weights_desc().get_size();
  // The copies in one buffer (each at a 4 KiB boundary): many allocations of
  // sizes that change from layer to layer would measure the allocator
  // (jemalloc, which keeps freed memory, held on to each size).
  torch::Tensor copy_storage;
  if (cold_weights) {
    // The same size for every layer, so that each call reuses the last one's
    // buffer (512 MB: enough copies that they come from memory).
    const std::size_t stride = (bytes + 4095) / 4096 * 4096, total = std::max(std::size_t(512) << 20, stride);
    const std::size_t count = total / stride;
    copy_storage = torch::empty({static_cast<int64_t>(total + 4096)}, torch::kUInt8);
    auto* base = reinterpret_cast<std::uint8_t*>((reinterpret_cast<std::uintptr_t>(copy_storage.data_ptr()) + 4095) /
                                                 4096 * 4096);
    for (std::size_t k = 0; k < count; ++k) {
      std::memcpy(base + k * stride, mw.get_data_handle(), bytes);
      copies.emplace_back(pd.weights_desc(), engine, base + k * stride);
    }
  }
  const dnnl::convolution_forward conv(pd);
  std::size_t next = 0;
  auto run = [&] {
    next = (next + 1) % copies.size();
    conv.execute(stream, {{DNNL_ARG_SRC, ms}, {DNNL_ARG_WEIGHTS, copies[next]}, {DNNL_ARG_DST, md}});
    stream.wait();
  };
  run();
  std::vector<double> times;
  for (int i = 0; i < repeats; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    run();
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(times.begin(), times.end());
  return times;
}
#endif

}  // namespace hsure::bench
