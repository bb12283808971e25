#include "model/precision.h"

#include <ATen/autocast_mode.h>
#include <torch/version.h>

#include <fstream>

#include "util/error.h"

#if TORCH_VERSION_MAJOR > 2 || (TORCH_VERSION_MAJOR == 2 && TORCH_VERSION_MINOR >= 4)
#define HSURE_AUTOCAST_DEVICE_API 1
#endif

namespace hsure::model {

Precision parse_precision(const std::string& s) {
  if (s == "fp32") return Precision::Fp32;
  if (s == "bf16") return Precision::Bf16;
  if (s == "fp16") return Precision::Fp16;
  throw Error("precision '" + s + "' is not one of: fp32, bf16, fp16");
}

namespace {
// The first "flags" line of /proc/cpuinfo, padded with spaces so that a
// flag is found as " name " (avx512f is not a prefix match of avx512fp16).
const std::string& cpu_flags() {
  static const std::string flags = [] {
    std::ifstream in("/proc/cpuinfo");
    for (std::string line; std::getline(in, line);)
      if (line.rfind("flags", 0) == 0) return line.substr(line.find(':') + 1) + " ";
    return std::string();
  }();
  return flags;
}
bool has_flag(const char* flag) { return cpu_flags().find(std::string(" ") + flag + " ") != std::string::npos; }
}  // namespace

bool cpu_has_native_bf16() { return has_flag("avx512_bf16") || has_flag("amx_bf16"); }
bool cpu_has_avx512() { return has_flag("avx512f"); }

bool emulated_bf16(Precision p, torch::DeviceType device) {
  return device == torch::kCPU && p == Precision::Bf16 && !cpu_has_native_bf16();
}

Precision resolve_precision(const std::string& s, torch::DeviceType device) {
  if (s != "auto") return parse_precision(s);
  if (device == torch::kCUDA) return Precision::Fp16;
  return cpu_has_native_bf16() ? Precision::Bf16 : Precision::Fp32;
}

std::string to_string(Precision p) { return p == Precision::Fp32 ? "fp32" : p == Precision::Bf16 ? "bf16" : "fp16"; }

torch::ScalarType dtype_of(Precision p) {
  return p == Precision::Bf16 ? torch::kBFloat16 : p == Precision::Fp16 ? torch::kHalf : torch::kFloat32;
}

AutocastGuard::AutocastGuard(torch::DeviceType device, Precision precision) : device_(device) {
  if (precision == Precision::Fp32) return;
  const at::ScalarType dtype = dtype_of(precision);
  active_ = true;
#ifdef HSURE_AUTOCAST_DEVICE_API
  was_enabled_ = at::autocast::is_autocast_enabled(device);
  at::autocast::set_autocast_dtype(device, dtype);
  at::autocast::set_autocast_enabled(device, true);
#else
  if (device == torch::kCPU) {
    was_enabled_ = at::autocast::is_cpu_enabled();
    at::autocast::set_autocast_cpu_dtype(dtype);
    at::autocast::set_cpu_enabled(true);
  } else {
    was_enabled_ = at::autocast::is_enabled();
    at::autocast::set_autocast_gpu_dtype(dtype);
    at::autocast::set_enabled(true);
  }
#endif
  at::autocast::increment_nesting();
}

AutocastGuard::~AutocastGuard() {
  if (!active_) return;
  if (at::autocast::decrement_nesting() == 0) at::autocast::clear_cache();
#ifdef HSURE_AUTOCAST_DEVICE_API
  at::autocast::set_autocast_enabled(device_, was_enabled_);
#else
  if (device_ == torch::kCPU)
    at::autocast::set_cpu_enabled(was_enabled_);
  else
    at::autocast::set_enabled(was_enabled_);
#endif
}

}  // namespace hsure::model
