#pragma once
// `hsure-data import`: real captures listed in a manifest (docs/dataset.md)
// become a dataset labelled exactly like a simulated one.
#include <string>

namespace hsure::data {

struct ImportSummary {
  int scenes = 0;
};

// Throws hsure::Error naming the file for a missing or unreadable frame,
// inconsistent sizes or step counts; nothing is left under `out` then.
ImportSummary import_captures(const std::string& manifest_path, const std::string& out, bool progress = true);

}  // namespace hsure::data
