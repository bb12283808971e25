// hsure-infer: reconstruction from a phase map now; network inference joins here.
#include <CLI/CLI.hpp>
#include <spdlog/spdlog.h>

#include "infer/reconstruct.h"

int main(int argc, char** argv) {
  CLI::App app{"HSURE inference: 3D measurement from fringe phase"};
  app.require_subcommand(1);
  hsure::infer::ReconstructOptions o;
  std::string axis, mask;
  double periods = 0;
  auto* rec = app.add_subcommand("reconstruct", "point cloud, height and XYZ maps from an absolute phase map");
  rec->add_option("--phase", o.phase, "absolute phase of the highest frequency: float32 TIFF or file.h5:/dataset")
      ->required();
  rec->add_option("--calib", o.calib, "calibration YAML (ours or OpenCV stereo keys)")->required();
  rec->add_option("--out", o.out, "output folder")->required();
  rec->add_option("--axis", axis, "projector axis the phase encodes (overrides the calibration)")
      ->check(CLI::IsMember({"rows", "cols"}));
  rec->add_option("--periods", periods, "fringe count of the highest frequency (overrides the calibration)")
      ->check(CLI::PositiveNumber);
  rec->add_option("--mask", mask, "8-bit mask image, nonzero = valid");
  CLI11_PARSE(app, argc, argv);
  try {
    if (!axis.empty()) o.overrides.axis = hsure::fpp::parse_phase_axis(axis);
    if (periods > 0) o.overrides.fringe_count = periods;
    if (!mask.empty()) o.mask = mask;
    const auto s = hsure::infer::reconstruct(o);
    spdlog::info("{} points ({} pixels skipped), height {:.4f} .. {:.4f} mm, mean {:.4f} mm; wrote {}/points.ply",
                 s.num_points, s.num_skipped, s.height_min_mm, s.height_max_mm, s.height_mean_mm, o.out);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
  return 0;
}
