#include "data/pattern_export.h"

#include <cmath>
#include <filesystem>

#include "fpp/image_io.h"
#include "util/atomic_file.h"
#include "util/version.h"

namespace hsure::data {

fpp::DesignReport export_patterns(const RigConfig& rig, const std::string& out_dir) {
  rig.Check();
  std::filesystem::create_directories(out_dir);
  fpp::DesignReport report = fpp::analyse_design(rig.fringes, rig.sampling);
  nlohmann::json design = report.to_json();
  design["hsure_version"] = version();
  design["git_commit"] = git_commit();
  write_file_atomic(out_dir + "/design.json", design.dump(2) + "\n");
  write_file_atomic(out_dir + "/rig.yaml", rig.ToYaml());
  fpp::require_valid_design(report);

  fpp::write_png8(out_dir + "/hfcf.png", fpp::Hfcf(rig.fringes).render());
  const std::size_t n = rig.fringes.num_frequencies();
  for (std::size_t i = 0; i < n; ++i) {
    const auto frames = fpp::render_psp(rig.fringes, i);
    for (std::size_t m = 0; m < frames.size(); ++m) {
      char name[32];
      std::snprintf(name, sizeof name, "_%02zu.png", m);
      fpp::write_png8(out_dir + "/psp/" + fpp::FringeSet::frequency_name(i, n) + name, frames[m]);
    }
  }
  fpp::ColormapOptions cm;
  cm.label = "log10(1+|F|)";
  fpp::write_colormap_png(out_dir + "/spectrum.png", report.spectrum, cm);
  return report;
}

}  // namespace hsure::data
