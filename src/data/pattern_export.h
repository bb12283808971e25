#pragma once
// `hsure-data pattern`: the projector images of a rig and its design report.
//   OUT/hfcf.png            HFCF at projector resolution, 8-bit
//   OUT/psp/<freq>_<m>.png  PSP frames, 8-bit
//   OUT/spectrum.png        log10(1 + |FFT|) of the pattern as the camera samples it
//   OUT/design.json         the design report (written even when the design fails)
//   OUT/rig.yaml            the effective rig configuration
#include <string>

#include "data/rig.h"
#include "fpp/design.h"

namespace hsure::data {

// Throws hsure::Error when the design is rejected (after writing design.json).
fpp::DesignReport export_patterns(const RigConfig& rig, const std::string& out_dir);

}  // namespace hsure::data
