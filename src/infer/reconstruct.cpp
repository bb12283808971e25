#include "infer/reconstruct.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>

#include "data/h5_io.h"
#include "fpp/image_io.h"
#include "fpp/ply.h"
#include "util/atomic_file.h"
#include "util/error.h"
#include "util/version.h"

namespace hsure::infer {

cv::Mat load_phase_map(const std::string& spec) {
  if (data::is_h5_path(spec) && !std::filesystem::exists(spec)) {
    const auto p = data::parse_h5_path(spec);
    return data::read_h5_map(p.file, p.dataset);
  }
  const cv::Mat img = fpp::read_image(spec);
  check(img.channels() == 1 && (img.depth() == CV_32F || img.depth() == CV_64F),
        "phase map '" + spec + "' must be a single-channel float32 TIFF (absolute phase in radians)");
  cv::Mat out;
  img.convertTo(out, CV_32F);
  return out;
}

ReconstructSummary reconstruct(const ReconstructOptions& o) {
  {
    const std::string phase_file = data::is_h5_path(o.phase) ? data::parse_h5_path(o.phase).file : o.phase;
    for (const char* name : {"points.ply", "height_mm.tiff", "xyz.tiff", "height.png", "summary.json"})
      check_output_is_not_an_input(o.out + "/" + name, {phase_file, o.calib, o.mask.value_or("")},
                                   std::string("--out's ") + name);
  }
  const fpp::Calibration calib = fpp::load_calibration(o.calib, o.overrides);
  const cv::Mat phase = load_phase_map(o.phase);
  cv::Mat mask;
  if (o.mask) {
    const cv::Mat m = fpp::read_image(*o.mask);
    check(m.channels() == 1, "mask '" + *o.mask + "' must be a single-channel image");
    check(m.size() == phase.size(), "mask '" + *o.mask + "' is " + std::to_string(m.cols) + "x" +
                                        std::to_string(m.rows) + " but the phase map is " + std::to_string(phase.cols) +
                                        "x" + std::to_string(phase.rows));
    cv::compare(m, 0, mask, cv::CMP_NE);
  }
  const fpp::TriangulationResult tri = fpp::triangulate(calib, phase, mask);

  ReconstructSummary s;
  s.width = phase.cols;
  s.height = phase.rows;
  s.num_points = tri.num_valid;
  s.num_skipped = static_cast<int>(phase.total()) - tri.num_valid;
  double sum = 0;
  s.height_min_mm = INFINITY;
  s.height_max_mm = -INFINITY;
  for (int y = 0; y < phase.rows; ++y)
    for (int x = 0; x < phase.cols; ++x) {
      if (!tri.valid.at<uchar>(y, x)) continue;
      const double h = tri.height_mm.at<float>(y, x);
      sum += h;
      s.height_min_mm = std::min(s.height_min_mm, h);
      s.height_max_mm = std::max(s.height_max_mm, h);
    }
  s.height_mean_mm = sum / tri.num_valid;

  std::filesystem::create_directories(o.out);
  fpp::write_ply(o.out + "/points.ply", tri.xyz, tri.valid, {{"height_mm", tri.height_mm}, {"phase", phase}});
  fpp::write_tiff_f32(o.out + "/height_mm.tiff", tri.height_mm);
  fpp::write_tiff_f32(o.out + "/xyz.tiff", tri.xyz);
  fpp::ColormapOptions cm;
  cm.lo = s.height_min_mm;
  cm.hi = s.height_max_mm;
  cm.label = "height (mm)";
  fpp::write_colormap_png(o.out + "/height.png", tri.height_mm, cm);
  const nlohmann::json j = {
      {"phase", o.phase},
      {"calibration", o.calib},
      {"phase_axis", fpp::to_string(calib.axis)},
      {"fringe_count", calib.fringe_count},
      {"width", s.width},
      {"height", s.height},
      {"num_points", s.num_points},
      {"num_skipped", s.num_skipped},
      {"height_mm", {{"min", s.height_min_mm}, {"max", s.height_max_mm}, {"mean", s.height_mean_mm}}},
      {"hsure_version", version()},
      {"git_commit", git_commit()}};
  write_file_atomic(o.out + "/summary.json", j.dump(2) + "\n");
  return s;
}

}  // namespace hsure::infer
