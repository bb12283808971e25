#pragma once
// A rig configuration (configs/rigs/*.yaml): projector and camera sampling
// and the fringe set. Documented in docs/configs.md.
#include <string>
#include <vector>

#include "fpp/design.h"
#include "fpp/pattern.h"

namespace hsure::data {

struct RigConfig {
  fpp::FringeSet fringes;
  fpp::SamplingModel sampling;

  void Check() const;
  // Reads the file, applies "key.path=value" overrides, rejects unknown keys.
  static RigConfig Load(const std::string& path, const std::vector<std::string>& overrides = {});
  // The effective configuration, in the file's schema.
  std::string ToYaml() const;
};

}  // namespace hsure::data
