#pragma once
// The arithmetic precision of a network's forward pass, one concept for
// training and inference: fp32, bf16 (CPU autocast or the oneDNN plan) or
// fp16 (CUDA only).
#include <torch/torch.h>

#include <string>

namespace hsure::model {

enum class Precision { Fp32, Bf16, Fp16 };
Precision parse_precision(const std::string& s);  // fp32 | bf16 | fp16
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
