// hsure-data: patterns now; simulation, import and inspection join here.
#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "data/pattern_export.h"
#include "util/error.h"

int main(int argc, char** argv) {
  CLI::App app{"HSURE data tool: projector patterns and their design check"};
  app.require_subcommand(1);
  std::string rig_path, out_dir;
  std::vector<std::string> overrides;
  auto* pattern = app.add_subcommand("pattern", "write the HFCF, PSP sequences, spectrum and design report of a rig");
  pattern->add_option("--rig", rig_path, "rig configuration (configs/rigs/*.yaml)")->required()->check(CLI::ExistingFile);
  pattern->add_option("--out", out_dir, "output folder")->required();
  pattern->add_option("--set", overrides, "override a rig value, e.g. --set fringes.carrier_periods_px=[4,6,9]");
  CLI11_PARSE(app, argc, argv);
  try {
    if (*pattern) {
      const auto rig = hsure::data::RigConfig::Load(rig_path, overrides);
      const auto report = hsure::data::export_patterns(rig, out_dir);
      spdlog::info("design ok: p_min {:.3g} projector px, finest camera period {:.3g} px", report.p_min_projector_px,
                   report.finest_period_camera_px);
      for (const auto& g : report.groups)
        spdlog::info("  {:>4}: carrier {:.4f} cyc/px, gap {:.1f} bins, crosstalk {:.1f} dB", g.name,
                     g.carrier_cycles_per_px, g.gap_to_other_groups_bins, g.crosstalk_db);
      spdlog::info("wrote {}/hfcf.png, psp/, spectrum.png, design.json", out_dir);
    }
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
  return 0;
}
