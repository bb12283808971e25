#pragma once
// The arithmetic precision of a network's forward pass, one concept for
// training and inference: fp32, bf16 (CPU autocast or the oneDNN plan) or
// fp16 (CUDA only).
#include <torch/torch.h>

#include <string>

namespace hsure::model {

enum class Precision { Fp32, Bf16, Fp16 };
Precision parse_precision(const std::string& s);  // fp32 | bf16 | fp16
// True when /proc/cpuinfo lists avx512_bf16 or amx_bf16: bf16 convolutions
// run natively. Elsewhere (AVX2-only CPUs) oneDNN and ATen emulate them,
// slower than fp32 (docs/performance.md).
bool cpu_has_native_bf16();
// True for bf16 on a CPU without native bf16 arithmetic: it runs, emulated,
// many times slower than fp32 (the tools warn; auto never chooses it).
bool emulated_bf16(Precision p, torch::DeviceType device);
// True when /proc/cpuinfo lists avx512f.
bool cpu_has_avx512();
// A precision name or "auto" for this device: auto is fp16 on CUDA, bf16 on
// a CPU with native bf16 arithmetic and fp32 on other CPUs.
Precision resolve_precision(const std::string& s, torch::DeviceType device);
std::string to_string(Precision p);
// The tensor dtype of a precision: float32, bfloat16 or float16.
torch::ScalarType dtype_of(Precision p);

// Enables autocast to `precision` on the device type for its lifetime
// (nothing for fp32). Compiles against LibTorch 1.13 and 2.x.
class AutocastGuard {
 public:
  AutocastGuard(torch::DeviceType device, Precision precision);
  ~AutocastGuard();
  AutocastGuard(const AutocastGuard&) = delete;
  AutocastGuard& operator=(const AutocastGuard&) = delete;

 private:
  torch::DeviceType device_;
  bool active_ = false, was_enabled_ = false;
};

}  // namespace hsure::model
