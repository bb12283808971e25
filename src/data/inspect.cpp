#include "data/inspect.h"

#include <cmath>
#include <sstream>

#include "data/dataset.h"

namespace hsure::data {

nlohmann::json inspect_dataset(const std::string& path) {
  const DatasetReader ds(path);
  const DatasetInfo& info = ds.info();
  const std::size_t nf = info.fringes.num_frequencies();
  nlohmann::json j;
  j["path"] = path;
  j["kind"] = info.kind;
  j["generator_version"] = info.generator_version;
  j["scenes"] = info.num_scenes;
  j["width"] = info.size.width;
  j["height"] = info.size.height;
  j["fringe_counts"] = info.fringes.fringe_counts;
  j["unwrapping"] = fpp::to_string(info.fringes.unwrapping);
  j["psp_steps"] = info.fringes.psp_steps;
  j["sequence_frames"] = info.sequence_frames;
  if (info.shard_count > 1)
    j["shard"] = {{"index", info.shard_index},
                  {"count", info.shard_count},
                  {"first_scene", info.first_scene},
                  {"total_scenes", info.total_scenes}};
  int counts[3] = {0, 0, 0};
  for (auto s : ds.split()) counts[std::min<int>(s, 2)]++;
  j["split"] = {{"train", counts[0]}, {"val", counts[1]}, {"test", counts[2]}};

  struct Acc {
    double n = 0, sn = 0, sn2 = 0, sd = 0, sd2 = 0, mod = 0;
    double err_n = 0, abs_err = 0, sq_err = 0, order_err = 0;
  };
  std::vector<Acc> acc(nf);
  double mask_pixels = 0, total_pixels = 0;
  for (int s = 0; s < ds.size(); ++s) {
    const cv::Mat mask = ds.mask(s);
    mask_pixels += cv::countNonZero(mask);
    total_pixels += static_cast<double>(mask.total());
    for (std::size_t i = 0; i < nf; ++i) {
      const cv::Mat n = ds.map("/n_star", s, int(i)), d = ds.map("/d_star", s, int(i)),
                    m = ds.map("/modulation", s, int(i));
      cv::Mat truth, psp_abs;
      if (info.has_truth) {
        truth = ds.map("/truth/phase", s, int(i));
        psp_abs = ds.map("/phase_psp", s, int(i));
      }
      Acc& a = acc[i];
      for (int y = 0; y < mask.rows; ++y)
        for (int x = 0; x < mask.cols; ++x) {
          if (!mask.at<uchar>(y, x)) continue;
          const double nv = n.at<float>(y, x), dv = d.at<float>(y, x);
          a.n += 1;
          a.sn += nv;
          a.sn2 += nv * nv;
          a.sd += dv;
          a.sd2 += dv * dv;
          a.mod += m.at<float>(y, x);
          if (!info.has_truth) continue;
          const double t = truth.at<float>(y, x);
          if (!std::isfinite(t)) continue;
          const double e = std::remainder(std::atan2(nv, dv) - t, 2 * M_PI);
          a.err_n += 1;
          a.abs_err += std::abs(e);
          a.sq_err += e * e;
          a.order_err += std::abs(psp_abs.at<float>(y, x) - t) > M_PI;
        }
    }
  }
  j["mask_fraction"] = total_pixels > 0 ? mask_pixels / total_pixels : 0.0;
  for (std::size_t i = 0; i < nf; ++i) {
    const Acc& a = acc[i];
    const double n = std::max(a.n, 1.0);
    nlohmann::json f = {{"name", fpp::FringeSet::frequency_name(i, nf)},
                        {"n_star_mean", a.sn / n},
                        {"n_star_std", std::sqrt(std::max(0.0, a.sn2 / n - (a.sn / n) * (a.sn / n)))},
                        {"d_star_mean", a.sd / n},
                        {"d_star_std", std::sqrt(std::max(0.0, a.sd2 / n - (a.sd / n) * (a.sd / n)))},
                        {"modulation_mean", a.mod / n}};
    if (info.has_truth && a.err_n > 0) {
      f["psp_wrapped_mae_rad"] = a.abs_err / a.err_n;
      f["psp_wrapped_rms_rad"] = std::sqrt(a.sq_err / a.err_n);
      f["psp_tpu_order_error_rate"] = a.order_err / a.err_n;
    }
    j["frequencies"].push_back(f);
  }
  return j;
}

std::string format_inspection(const nlohmann::json& j) {
  std::ostringstream s;
  s << j["path"].get<std::string>() << ": " << j["kind"].get<std::string>() << " dataset ("
    << j["generator_version"].get<std::string>() << "), " << j["scenes"] << " scenes of " << j["width"] << "x"
    << j["height"] << "; split train/val/test " << j["split"]["train"] << "/" << j["split"]["val"] << "/"
    << j["split"]["test"] << "; composite mask covers " << 100.0 * j["mask_fraction"].get<double>() << "% of pixels\n";
  if (j.contains("shard")) {
    const auto& sh = j["shard"];
    const int first = sh["first_scene"];
    s << "shard " << sh["index"] << "/" << sh["count"] << ": global scenes " << first << ".."
      << first + j["scenes"].get<int>() - 1 << " of " << sh["total_scenes"] << " (join with hsure-data merge)\n";
  }
  s << "freq   N* mean/std        D* mean/std        modulation  PSP MAE (rad)  PSP RMS (rad)  order errors\n";
  for (const auto& f : j["frequencies"]) {
    char line[256];
    std::snprintf(line, sizeof line, "%-5s  %+.4f / %.4f   %+.4f / %.4f   %.4f", f["name"].get<std::string>().c_str(),
                  f["n_star_mean"].get<double>(), f["n_star_std"].get<double>(), f["d_star_mean"].get<double>(),
                  f["d_star_std"].get<double>(), f["modulation_mean"].get<double>());
    s << line;
    if (f.contains("psp_wrapped_mae_rad")) {
      std::snprintf(line, sizeof line, "      %.5f        %.5f        %.4f%%", f["psp_wrapped_mae_rad"].get<double>(),
                    f["psp_wrapped_rms_rad"].get<double>(), 100.0 * f["psp_tpu_order_error_rate"].get<double>());
      s << line;
    }
    s << "\n";
  }
  return s.str();
}

}  // namespace hsure::data
