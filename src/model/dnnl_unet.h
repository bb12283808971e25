#pragma once
// The bf16 or float32 CPU forward pass of a folded UNet as one plan of oneDNN
// primitives over buffers allocated once per input size. ATen 1.13 reorders
// every convolution's weights into oneDNN's blocked layout on every call,
// allocates (and page-faults) every activation anew and runs ReLU, the skip
// concatenation and the pixel shuffle as separate passes; here the weights
// are reordered once, ReLU is a post-op, the decoder's concatenation is
// replaced by two convolutions summing into one output (conv(cat(s, u), W) =
// conv(s, W_s) + conv(u, W_u), oneDNN's sum post-op), the upsampling and the
// convolution of its output are merged into four 2x2 convolutions of the
// low-resolution input, one per output sub-pixel (27% fewer multiply-adds
// for that pair, no upsampled image; see SubPixelMerge), whose outputs one
// copy interleaves, and max pooling is a vectorised loop. bf16 activations are NHWC; float32
// ones are in oneDNN's channel blocks (8 channels on AVX2, 16 on AVX-512),
// the layout of its fast float32 kernels, which ATen reorders into and out
// of around every convolution. Available where the build found the system
// oneDNN that LibTorch itself uses (src/model/CMakeLists.txt); bf16 where
// the CPU has AVX-512 (oneDNN has no bf16 kernels for AVX2-only CPUs);
// tests/test_model.cpp bounds both against the float64 network of their
// weights, the fp32 network and ATen's path of the same precision.
#include <torch/torch.h>

#include <array>
#include <cstdint>
#include <memory>
#include <vector>

namespace hsure::model {

// One folded convolution: weight [O, I, kh, kw] and bias [O].
struct FoldedConv {
  torch::Tensor w, b;
};

struct FoldedUNetWeights {
  std::vector<std::array<FoldedConv, 2>> enc, dec;  // dec[j] is decoder stage j (the deepest first)
  std::array<FoldedConv, 2> bottleneck;
  // The 2x2 stride-2 transposed convolutions as 1x1 convolutions with 4 x out
  // channels, output channel o * 4 + dy * 2 + dx (as InferenceUNet builds them).
  std::vector<FoldedConv> up;
  FoldedConv head;
  // The input channels of enc[0][0] that are real, the others its zero
  // padding (InferenceUNet pads to 8 for ATen); 0: all are real.
  int64_t in_channels = 0;
};

// One step of a profiled pass (DnnlUNet::forward): what it is, at which
// level (0 the full resolution; the bottleneck at the network's depth), and
// its wall time, each step waited for before the next starts.
struct PassStep {
  // input: the NCHW float32 input into the plan's input buffer;
  // enc_a, enc_b: the encoder convolutions; pool: max pooling; bottleneck_a,
  // bottleneck_b; sub_pixel: the four 2x2 convolutions of a decoder stage;
  // interleave: their outputs into the decoder's, with the border bias
  // corrections; dec_up: an unmerged stage's 3x3 convolution of the
  // interleaved upsampling; dec_a: the skip part, summed onto them; dec_b; head; output:
  // the float32 head output into the returned NCHW tensor.
  const char* name;
  int64_t level;
  double seconds;
};

// Which decoder stages run merged (the 2x2 sub-pixel convolutions) or as
// the upsampling's 1x1 convolution followed by the 3x3 one. Merging a stage
// costs one matmul of its weights, paid on its first plan; auto: bf16 every
// stage, float32 where that pays back within two passes of the input size
// (Impl::merge_pays); always, never: for tests.
enum class SubPixelMerge { kAuto, kAlways, kNever };

class DnnlUNet {
 public:
  // type: the activations' and weights' type, bf16 or float32.
  explicit DnnlUNet(const FoldedUNetWeights& weights, torch::ScalarType type = torch::kBFloat16,
                    SubPixelMerge merge = SubPixelMerge::kAuto);
  ~DnnlUNet();
  // x: [N, C, H, W] float32 on the CPU, H and W multiples of 2^depth, C at
  // most the first convolution's input channels (the others read as zero).
  // Returns [N, out, H, W] float32, or an undefined tensor where oneDNN has
  // only its reference kernels for these shapes or the network does not fit
  // the layout (fits() false; the caller then uses ATen).
  // Networks of one shape share a pool of activation buffers: a call takes a
  // free set (or makes one), so calls may run at the same time.
  // With profile, each step is waited for, timed and appended to it
  // (bench/pass_profile.cpp); without, the steps are not waited for.
  torch::Tensor forward(const torch::Tensor& x, std::vector<PassStep>* profile = nullptr) const;
  // The one-time work of forward() for inputs [n, *, h, w] on the calling
  // thread's OpenMP thread count, without running a pass: the primitives,
  // the weights reordered, and `workspaces` sets of activation buffers for
  // the networks of this shape, their pages touched. Returns false where
  // forward() would fall back to ATen (reference kernels for these shapes).
  bool prepare(int64_t n, int64_t h, int64_t w, int workspaces = 1) const;
  // Per decoder stage j (the deepest first), whether the plan for inputs
  // [n, *, h, w] runs it merged (SubPixelMerge); builds that plan.
  std::vector<bool> merged_stages(int64_t n, int64_t h, int64_t w) const;
  // False for a float32 network whose widths are not whole channel blocks
  // (the blocked layout holds whole blocks); forward() then runs nothing.
  bool fits() const;
  // True where this build has the shared oneDNN and oneDNN has kernels of
  // this type for this CPU (bf16: AVX-512 or AMX, not AVX2-only CPUs).
  static bool available(torch::ScalarType type = torch::kBFloat16);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace hsure::model
