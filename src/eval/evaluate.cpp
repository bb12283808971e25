#include "eval/evaluate.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <exception>
#include <filesystem>
#include <functional>
#include <optional>
#include <sstream>
#include <thread>
#include <vector>

#include "data/dataset.h"
#include "eval/metrics.h"
#include "infer/prediction.h"
#include "infer/recalibration.h"
#include "util/atomic_file.h"
#include "util/error.h"
#include "util/version.h"

namespace fs = std::filesystem;

namespace hsure::eval {

namespace {

double wrap(double x) { return std::remainder(x, 2 * M_PI); }

struct Acc {
  double abs = 0, sq = 0;
  std::size_t n = 0;
  void add(double e) {
    abs += std::abs(e);
    sq += e * e;
    ++n;
  }
  double mae() const { return n ? abs / n : NAN; }
  double rmse() const { return n ? std::sqrt(sq / n) : NAN; }
};

// Reference phase and height of a scene: exact (simulated) or PSP (captures).
struct Reference {
  std::vector<cv::Mat> phase;
  cv::Mat height, mask, object;
};

// The phase variance of a prediction's frame before any recalibration: from
// its data and model variances, as hsure-infer computes s2_phi before it
// applies a run's variance map.
cv::Mat raw_phase_variance(const infer::PredictionReader& p, int row, int freq) {
  const cv::Mat n = p.map("/s2_data_n", row, freq) + p.map("/s2_model_n", row, freq),
                d = p.map("/s2_data_d", row, freq) + p.map("/s2_model_d", row, freq);
  return fpp::phase_variance(p.map("/mu_n", row, freq), p.map("/mu_d", row, freq), n, d);
}

// The interval recalibration of each frequency's run, where its
// recalibration.json has one, with the height-step model whose sigma its
// quantiles multiply.
struct IntervalFit {
  IntervalRecalibration interval;
  fpp::HeightStepModel height_step;
};
std::vector<std::optional<IntervalFit>> interval_recalibrations(const infer::PredictionReader& p, std::size_t nf) {
  std::vector<std::optional<IntervalFit>> out(nf);
  const auto& a = p.attributes();
  if (!a.contains("runs") || a["runs"].size() != nf) return out;
  // Quantiles fitted on another kind of prediction's sigma (the ensemble's
  // for a single snapshot) do not hold for this one's.
  for (std::size_t i = 0; i < nf; ++i) {
    const auto fit =
        infer::recalibration_for(a["runs"][i].value("dir", ""), infer::RecalibrationFor::OfPrediction(a, i));
    if (fit && fit->contains("interval"))
      out[i] = IntervalFit{IntervalRecalibration::FromJson((*fit)["interval"]), infer::height_step_model_of(*fit)};
  }
  return out;
}

Reference reference(const data::DatasetReader& ds, int scene) {
  Reference r;
  const bool truth = ds.info().has_truth;
  for (std::size_t i = 0; i < ds.info().fringes.num_frequencies(); ++i)
    r.phase.push_back(ds.map(truth ? "/truth/phase" : "/phase_psp", scene, static_cast<int>(i)));
  r.height = ds.map(truth ? "/truth/height_mm" : "/height_psp_mm", scene);
  r.mask = ds.mask(scene);
  if (truth) r.object = ds.map_u8("/truth/object_id", scene);
  return r;
}

// A prediction is compared only with the dataset it was inferred on (the
// same file, however its path is spelled), frame by frame at its size.
void check_made_on(const infer::PredictionReader& p, const std::string& file, const data::DatasetReader& ds,
                   const std::string& data) {
  const std::string stored = p.attributes().value("dataset", "");
  check(same_file(stored, data), "'" + file + "' was inferred on '" + (stored.empty() ? std::string("?") : stored) +
                                     "', not on '" + data + "': evaluate it with the dataset it was made from");
  const cv::Size size = ds.info().size;
  check(p.frame_size() == size && p.frequencies() == static_cast<int>(ds.info().fringes.num_frequencies()),
        "'" + file + "' holds " + std::to_string(p.frame_size().width) + "x" + std::to_string(p.frame_size().height) +
            " maps of " + std::to_string(p.frequencies()) + " frequencies but '" + data + "' has " +
            std::to_string(size.width) + "x" + std::to_string(size.height) + " frames of " +
            std::to_string(ds.info().fringes.num_frequencies()) + ": it does not belong to this dataset");
  for (int r = 0; r < p.size(); ++r)
    check(p.scene_index(r) >= 0 && p.scene_index(r) < ds.size(),
          "'" + file + "': frame " + std::to_string(r) + " names scene " + std::to_string(p.scene_index(r)) + " but '" +
              data + "' has " + std::to_string(ds.size()) + " scenes");
}

// Runs every task, on as many threads as the machine has cores, and
// rethrows the first task's exception once all have finished.
void run_side_by_side(std::vector<std::function<void()>>& tasks) {
  const std::size_t threads = std::min<std::size_t>(tasks.size(), std::max(1u, std::thread::hardware_concurrency()));
  std::atomic<std::size_t> next{0};
  std::vector<std::exception_ptr> errors(tasks.size());
  const auto work = [&] {
    for (std::size_t k = next++; k < tasks.size(); k = next++) {
      try {
        tasks[k]();
      } catch (...) {
        errors[k] = std::current_exception();
      }
    }
  };
  std::vector<std::thread> pool;
  for (std::size_t t = 1; t < threads; ++t) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);
}

nlohmann::json evaluate_one(const infer::PredictionReader& p, const data::DatasetReader& ds, int ence_bins) {
  const std::size_t nf = ds.info().fringes.num_frequencies();
  const bool unc = p.has("/s2_phi");
  std::vector<Acc> wrapped(nf), unwrapped(nf);
  std::vector<std::size_t> order_err(nf, 0);
  Acc height;
  std::map<int, Acc> height_by_object;
  std::size_t mask_px = 0, valid_px = 0;
  // s_phi: the sigma judged against the wrapped residual (the root of the wrapped
  // second moment of s2_phi); s_phi_base: the root of the raw phase variance
  // under the fit's height-step model alone, whose multiples the
  // recalibrated intervals are.
  std::vector<std::vector<double>> r_phi(nf), s_phi(nf), s_phi_base(nf), r_n(nf), s_n(nf), r_d(nf), s_d(nf);
  const auto intervals = interval_recalibrations(p, nf);
  const bool steps =
      std::any_of(intervals.begin(), intervals.end(), [](const auto& f) { return f && !f->height_step.identity(); });
  // p_order_error against the order errors of the highest frequency, which
  // is where an error anywhere in the chain ends up.
  const bool has_p_order = unc && p.has("/p_order_error");
  std::vector<double> p_order;
  std::vector<bool> order_event;
  for (int row = 0; row < p.size(); ++row) {
    const int scene = p.scene_index(row);
    const Reference ref = reference(ds, scene);
    const cv::Mat h = p.map("/height_mm", row), po = has_p_order ? p.map("/p_order_error", row) : cv::Mat();
    const cv::Mat step = unc && steps ? fpp::height_step_mm(h, p.mask(row)) : cv::Mat();
    std::vector<cv::Mat> pw, pa, s2, s2_raw, mn, md, sn, sd, ln, ld;
    for (std::size_t i = 0; i < nf; ++i) {
      const int fi = static_cast<int>(i);
      pw.push_back(p.map("/phase_wrapped", row, fi));
      pa.push_back(p.map("/phase_abs", row, fi));
      if (unc) {
        s2.push_back(p.map("/s2_phi", row, fi));
        s2_raw.push_back(raw_phase_variance(p, row, fi));
        mn.push_back(p.map("/mu_n", row, fi));
        md.push_back(p.map("/mu_d", row, fi));
        sn.push_back(p.map("/s2_total_n", row, fi));
        sd.push_back(p.map("/s2_total_d", row, fi));
        ln.push_back(ds.map("/n_star", scene, fi));
        ld.push_back(ds.map("/d_star", scene, fi));
      }
    }
    for (int y = 0; y < ref.mask.rows; ++y)
      for (int x = 0; x < ref.mask.cols; ++x) {
        if (!ref.mask.at<uchar>(y, x)) continue;
        ++mask_px;
        const bool valid = std::isfinite(pa[0].at<float>(y, x));
        valid_px += valid;
        for (std::size_t i = 0; i < nf; ++i) {
          const double t = ref.phase[i].at<float>(y, x);
          if (!std::isfinite(t)) continue;
          const double ew = wrap(pw[i].at<float>(y, x) - t);
          wrapped[i].add(ew);
          if (unc) {
            const double v = s2[i].at<float>(y, x), v_raw = s2_raw[i].at<float>(y, x);
            if (v > 0 && std::isfinite(v) && v_raw > 0 && std::isfinite(v_raw)) {
              r_phi[i].push_back(ew);
              s_phi[i].push_back(std::sqrt(wrapped_second_moment(v)));
              s_phi_base[i].push_back(std::sqrt(
                  intervals[i] ? intervals[i]->height_step.apply(v_raw, step.empty() ? 0.0 : step.at<float>(y, x))
                               : v_raw));
            }
            const double vn = sn[i].at<float>(y, x), vd = sd[i].at<float>(y, x);
            if (vn > 0 && vd > 0) {
              r_n[i].push_back(mn[i].at<float>(y, x) - ln[i].at<float>(y, x));
              s_n[i].push_back(std::sqrt(vn));
              r_d[i].push_back(md[i].at<float>(y, x) - ld[i].at<float>(y, x));
              s_d[i].push_back(std::sqrt(vd));
            }
          }
          if (!valid) continue;
          const double eu = pa[i].at<float>(y, x) - t;
          unwrapped[i].add(eu);
          order_err[i] += std::abs(eu) > M_PI;
          if (i == 0 && has_p_order && std::isfinite(po.at<float>(y, x))) {
            p_order.push_back(po.at<float>(y, x));
            order_event.push_back(std::abs(eu) > M_PI);
          }
        }
        const double hv = h.at<float>(y, x), ht = ref.height.at<float>(y, x);
        if (std::isfinite(hv) && std::isfinite(ht)) {
          height.add(hv - ht);
          if (!ref.object.empty()) height_by_object[ref.object.at<uchar>(y, x)].add(hv - ht);
        }
      }
  }
  nlohmann::json j;
  j["frames"] = p.size();
  j["coverage"] = mask_px ? static_cast<double>(valid_px) / mask_px : 0.0;
  j["height_mae_mm"] = finite_or_null(height.mae());
  j["height_rmse_mm"] = finite_or_null(height.rmse());
  j["unwrapped_phase_mae_rad"] = finite_or_null(unwrapped[0].mae());
  j["fringe_order_error_rate"] = unwrapped[0].n ? static_cast<double>(order_err[0]) / unwrapped[0].n : 0.0;
  if (!p_order.empty()) j["order_error_probability"] = event_probability_metrics(p_order, order_event).to_json();
  for (const auto& [label, a] : height_by_object)
    if (label != 255) j["height_mae_mm_by_object"][std::to_string(label)] = finite_or_null(a.mae());
  UncertaintyOptions uo;
  uo.ence_bins = ence_bins;
  // The metrics of each frequency and residual, independent of each other,
  // computed side by side; the report is assembled in order afterwards.
  std::vector<std::optional<UncertaintyMetrics>> phi(nf), n_metrics(nf), d_metrics(nf);
  std::vector<nlohmann::json> phi_interval(nf);
  std::vector<std::function<void()>> tasks;
  for (std::size_t i = 0; i < nf; ++i) {
    if (!unc || r_phi[i].size() < 2) continue;
    tasks.emplace_back([&, i] { phi[i] = uncertainty_metrics(r_phi[i], s_phi[i], uo); });
    if (r_n[i].size() >= 2) {
      tasks.emplace_back([&, i] { n_metrics[i] = uncertainty_metrics(r_n[i], s_n[i], uo); });
      tasks.emplace_back([&, i] { d_metrics[i] = uncertainty_metrics(r_d[i], s_d[i], uo); });
    }
    if (intervals[i])
      tasks.emplace_back([&, i] {
        phi_interval[i] = recalibrated_interval_metrics(intervals[i]->interval, r_phi[i], s_phi_base[i], uo);
      });
  }
  run_side_by_side(tasks);
  for (std::size_t i = 0; i < nf; ++i) {
    nlohmann::json f = {
        {"name", fpp::FringeSet::frequency_name(i, nf)},
        {"wrapped_phase_mae_rad", finite_or_null(wrapped[i].mae())},
        {"unwrapped_phase_mae_rad", finite_or_null(unwrapped[i].mae())},
        {"fringe_order_error_rate", unwrapped[i].n ? static_cast<double>(order_err[i]) / unwrapped[i].n : 0.0}};
    if (phi[i]) {
      f["uncertainty"]["phi"] = phi[i]->to_json();
      if (intervals[i]) f["uncertainty"]["phi_interval_recalibrated"] = phi_interval[i];
      if (n_metrics[i]) {
        f["uncertainty"]["n"] = n_metrics[i]->to_json();
        f["uncertainty"]["d"] = d_metrics[i]->to_json();
      }
    }
    j["frequencies"].push_back(f);
  }
  const auto& a = p.attributes();
  j["attributes"] = a;
  if (a.contains("timings_s") && a["timings_s"].contains("network"))
    j["network_ms_per_frame"] = 1e3 * a["timings_s"]["network"].get<double>() / std::max(1, p.size());
  else if (a.contains("timings_s") && a["timings_s"].contains("ftp"))
    j["network_ms_per_frame"] = 1e3 * a["timings_s"]["ftp"].get<double>() / std::max(1, p.size());
  return j;
}

// PSP + TPU against the exact phase: the label-noise floor of the dataset.
nlohmann::json psp_floor(const data::DatasetReader& ds, const std::vector<int>& scenes) {
  const std::size_t nf = ds.info().fringes.num_frequencies();
  std::vector<Acc> wrapped(nf);
  Acc unwrapped, height;
  std::size_t order = 0;
  for (int s : scenes) {
    const Reference ref = reference(ds, s);
    const cv::Mat hp = ds.map("/height_psp_mm", s);
    std::vector<cv::Mat> n, d, pa;
    for (std::size_t i = 0; i < nf; ++i) {
      n.push_back(ds.map("/n_star", s, static_cast<int>(i)));
      d.push_back(ds.map("/d_star", s, static_cast<int>(i)));
    }
    const cv::Mat abs0 = ds.map("/phase_psp", s, 0);
    for (int y = 0; y < ref.mask.rows; ++y)
      for (int x = 0; x < ref.mask.cols; ++x) {
        if (!ref.mask.at<uchar>(y, x)) continue;
        for (std::size_t i = 0; i < nf; ++i) {
          const double t = ref.phase[i].at<float>(y, x);
          if (std::isfinite(t)) wrapped[i].add(wrap(std::atan2(n[i].at<float>(y, x), d[i].at<float>(y, x)) - t));
        }
        const double t0 = ref.phase[0].at<float>(y, x), a0 = abs0.at<float>(y, x);
        if (std::isfinite(t0) && std::isfinite(a0)) {
          unwrapped.add(a0 - t0);
          order += std::abs(a0 - t0) > M_PI;
        }
        const double hv = hp.at<float>(y, x), ht = ref.height.at<float>(y, x);
        if (std::isfinite(hv) && std::isfinite(ht)) height.add(hv - ht);
      }
  }
  nlohmann::json j = {{"height_mae_mm", finite_or_null(height.mae())},
                      {"height_rmse_mm", finite_or_null(height.rmse())},
                      {"unwrapped_phase_mae_rad", finite_or_null(unwrapped.mae())},
                      {"fringe_order_error_rate", unwrapped.n ? static_cast<double>(order) / unwrapped.n : 0.0},
                      {"coverage", 1.0}};
  for (std::size_t i = 0; i < nf; ++i)
    j["frequencies"].push_back(
        {{"name", fpp::FringeSet::frequency_name(i, nf)}, {"wrapped_phase_mae_rad", finite_or_null(wrapped[i].mae())}});
  return j;
}

std::string cell(const nlohmann::json& v, const char* fmt) {
  if (v.is_null()) return "n/a";
  char b[64];
  std::snprintf(b, sizeof b, fmt, v.get<double>());
  return b;
}

// A fraction shown in per cent.
std::string percent_cell(const nlohmann::json& v) {
  return v.is_null() ? "n/a" : cell(nlohmann::json(100.0 * v.get<double>()), "%.3f%%");
}

}  // namespace

nlohmann::json evaluate(const EvalRequest& q) {
  check(!q.predictions.empty(), "hsure-eval needs at least one --pred NAME=FILE");
  if (!q.out.empty()) {
    std::vector<std::string> inputs = {q.data};
    for (const auto& [name, file] : q.predictions) inputs.push_back(file);
    for (const char* name : {"report.json", "report.md"})
      check_output_is_not_an_input(q.out + "/" + name, inputs, std::string("--out's ") + name);
  }
  const data::DatasetReader ds(q.data);
  nlohmann::json report;
  report["dataset"] = fs::absolute(q.data).string();
  report["reference"] = ds.info().has_truth ? "exact phase and height of the simulation" : "PSP labels of the captures";
  report["ence_bins"] = q.ence_bins;
  std::vector<int> scenes;
  for (const auto& [name, file] : q.predictions) {
    const infer::PredictionReader p(file);
    check_made_on(p, file, ds, q.data);
    nlohmann::json m = evaluate_one(p, ds, q.ence_bins);
    m["name"] = name;
    m["file"] = file;
    report["methods"].push_back(m);
    if (scenes.empty())
      for (int r = 0; r < p.size(); ++r) scenes.push_back(p.scene_index(r));
  }
  if (ds.info().has_truth) {
    nlohmann::json floor = psp_floor(ds, scenes);
    floor["name"] = "PSP + TPU (label floor)";
    report["label_floor"] = floor;
  }
  if (!q.out.empty()) {
    fs::create_directories(q.out);
    report["hsure_version"] = version();
    report["git_commit"] = git_commit();
    write_file_atomic(q.out + "/report.json", report.dump(2) + "\n");
    write_file_atomic(q.out + "/report.md", format_report(report));
  }
  return report;
}

std::string format_report(const nlohmann::json& r) {
  std::ostringstream s;
  s << "# Evaluation\n\nDataset `" << r["dataset"].get<std::string>()
    << "`; reference: " << r["reference"].get<std::string>()
    << "; metrics over the composite mask (docs/metrics.md).\n\n";
  s << "## Accuracy\n\n| method | wrapped MAE high / mid / low (rad) | unwrapped MAE (rad) | height MAE (mm) | height "
       "RMSE (mm) "
       "| fringe-order errors | coverage | ms/frame (network) |\n|---|---|---|---|---|---|---|---|\n";
  std::vector<nlohmann::json> rows(r["methods"].begin(), r["methods"].end());
  if (r.contains("label_floor")) rows.push_back(r["label_floor"]);
  for (const auto& m : rows) {
    std::string w;
    for (const auto& f : m["frequencies"]) w += (w.empty() ? "" : " / ") + cell(f["wrapped_phase_mae_rad"], "%.4f");
    s << "| " << m["name"].get<std::string>() << " | " << w << " | " << cell(m["unwrapped_phase_mae_rad"], "%.4f")
      << " | " << cell(m["height_mae_mm"], "%.4f") << " | " << cell(m["height_rmse_mm"], "%.4f") << " | "
      << percent_cell(m["fringe_order_error_rate"]) << " | " << cell(m["coverage"], "%.3f") << " | "
      << (m.contains("network_ms_per_frame") ? cell(m["network_ms_per_frame"], "%.1f") : "-") << " |\n";
  }
  s << "\n## Phase uncertainty (s_phi against |wrapped-phase error|)\n\n| method | frequency | Spearman | Pearson | "
       "NLL | "
       "1-sigma cov. | 2-sigma cov. | MACE | miscal. area | ENCE ("
    << r["ence_bins"]
    << " bins) | AUSE |\n"
       "|---|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& m : r["methods"])
    for (const auto& f : m["frequencies"]) {
      if (!f.contains("uncertainty")) continue;
      const auto& u = f["uncertainty"]["phi"];
      s << "| " << m["name"].get<std::string>() << " | " << f["name"].get<std::string>() << " | "
        << cell(u["spearman"], "%.3f") << " | " << cell(u["pearson"], "%.3f") << " | " << cell(u["nll"], "%.3f")
        << " | " << cell(u["coverage_1sigma"], "%.3f") << " | " << cell(u["coverage_2sigma"], "%.3f") << " | "
        << cell(u["mace"], "%.3f") << " | " << cell(u["miscalibration_area"], "%.3f") << " | "
        << cell(u["ence"], "%.3f") << " | " << cell(u["ause"], "%.4f") << " |\n";
    }
  // The coverages that meet a target under heavy tails: the variance map
  // above fits the variance (ENCE), these intervals the quantiles. Rows
  // first, so each table is written only where a method has its numbers.
  std::ostringstream intervals;
  for (const auto& m : r["methods"])
    for (const auto& f : m["frequencies"]) {
      if (!f.contains("uncertainty") || !f["uncertainty"].contains("phi_interval_recalibrated")) continue;
      const auto& u = f["uncertainty"]["phi_interval_recalibrated"];
      intervals << "| " << m["name"].get<std::string>() << " | " << f["name"].get<std::string>() << " | "
                << cell(u["coverage_1sigma"], "%.3f") << " | " << cell(u["coverage_2sigma"], "%.3f") << " | "
                << cell(u["mace"], "%.3f") << " |\n";
    }
  if (!intervals.str().empty())
    s << "\n## Recalibrated intervals (+- s' times the quantiles of |r_phi| / s' on the scenes the recalibration "
         "was fitted on, s' the raw s_phi under its height-step model)\n\n| method | frequency | 1-sigma cov. | "
         "2-sigma cov. | MACE |\n|---|---|---|---|---|\n"
      << intervals.str();
  std::ostringstream p_order;
  for (const auto& m : r["methods"]) {
    if (!m.contains("order_error_probability")) continue;
    const auto& o = m["order_error_probability"];
    p_order << "| " << m["name"].get<std::string>() << " | " << percent_cell(o["observed_rate"]) << " | "
            << percent_cell(o["mean_probability"]) << " | " << cell(o["brier"], "%.5f") << " | "
            << cell(o["auroc"], "%.3f") << " | " << percent_cell(o["flagged"]) << " | " << cell(o["precision"], "%.3f")
            << " | " << cell(o["recall"], "%.3f") << " | " << percent_cell(o["unflagged_rate"]) << " |\n";
  }
  if (!p_order.str().empty())
    s << "\n## Fringe-order errors against p_order_error\n\n| method | order errors | mean p_order_error | Brier | "
         "AUROC | flagged (p > 0.5) | precision | recall | order errors left "
         "|\n|---|---|---|---|---|---|---|---|---|\n"
      << p_order.str();
  for (const auto& m : r["methods"])
    if (m.contains("height_mae_mm_by_object")) {
      s << "\nHeight MAE by object (" << m["name"].get<std::string>() << "):";
      for (const auto& [k, v] : m["height_mae_mm_by_object"].items())
        s << " object " << k << ": " << cell(v, "%.4f") << " mm;";
      s << "\n";
    }
  return s.str();
}

nlohmann::json fit_recalibration(const std::string& prediction, const std::string& data, int bins) {
  const infer::PredictionReader p(prediction);
  const data::DatasetReader ds(data);
  check_made_on(p, prediction, ds, data);
  check(p.has("/s2_phi"), "'" + prediction + "' has no uncertainty to recalibrate");
  const std::size_t nf = ds.info().fringes.num_frequencies();
  // Every fit is relative to the raw variance, so a prediction made with an
  // earlier recalibration gives the same fit as one made without.
  std::vector<std::vector<double>> residual(nf), s2_raw(nf), step_mm(nf);
  for (int row = 0; row < p.size(); ++row) {
    const Reference ref = reference(ds, p.scene_index(row));
    const cv::Mat step = fpp::height_step_mm(p.map("/height_mm", row), p.mask(row));
    for (std::size_t i = 0; i < nf; ++i) {
      const cv::Mat pw = p.map("/phase_wrapped", row, static_cast<int>(i)),
                    s2 = raw_phase_variance(p, row, static_cast<int>(i));
      for (int y = 0; y < pw.rows; ++y)
        for (int x = 0; x < pw.cols; ++x) {
          const double t = ref.phase[i].at<float>(y, x), v = s2.at<float>(y, x);
          if (!ref.mask.at<uchar>(y, x) || !std::isfinite(t) || !(v > 0) || !std::isfinite(v)) continue;
          residual[i].push_back(wrap(pw.at<float>(y, x) - t));
          s2_raw[i].push_back(v);
          step_mm[i].push_back(step.at<float>(y, x));
        }
    }
  }
  check(p.attributes().contains("runs"), "'" + prediction +
                                             "' lists no network runs (an FTP prediction, or one from "
                                             "another tool): there is no run to write a recalibration into");
  const auto& runs = p.attributes()["runs"];
  check(runs.size() == nf, "'" + prediction + "' does not list one run per frequency");
  nlohmann::json out;
  std::vector<std::string> dirs;
  std::vector<nlohmann::json> fits;
  // The frequencies' fits, independent of each other, side by side.
  std::vector<fpp::HeightStepModel> model(nf);
  std::vector<fpp::VarianceMap> map(nf);
  std::vector<IntervalRecalibration> interval(nf);
  std::vector<std::function<void()>> tasks;
  for (std::size_t i = 0; i < nf; ++i) {
    const std::string name = fpp::FringeSet::frequency_name(i, nf);
    check(!residual[i].empty(), "no valid pixel to fit the recalibration of the " + name + " frequency");
    tasks.emplace_back([&, i, name] {
      std::vector<double> s2_step(s2_raw[i].size()), sigma_step(s2_raw[i].size());
      try {
        model[i] = fit_height_step_model(residual[i], s2_raw[i], step_mm[i]);
        for (std::size_t k = 0; k < s2_step.size(); ++k) {
          s2_step[k] = model[i].apply(s2_raw[i][k], step_mm[i][k]);
          sigma_step[k] = std::sqrt(s2_step[k]);
        }
        map[i] = fit_variance_map(residual[i], s2_step, bins);
      } catch (const Error& e) {
        throw Error("the " + name + " frequency of '" + prediction + "': " + e.what());
      }
      interval[i] = IntervalRecalibration::Fit(residual[i], sigma_step);
    });
  }
  run_side_by_side(tasks);
  for (std::size_t i = 0; i < nf; ++i) {
    const nlohmann::json j = {{"height_step", infer::height_step_model_json(model[i])},
                              {"variance_map", infer::variance_map_json(map[i])},
                              {"bins", bins},
                              {"fitted_on", prediction},
                              {"pixels", residual[i].size()},
                              {"definition",
                               "s2' = exp(a + b log s2_phi + c log(g + g0_mm)), s2_phi raw and g the largest height "
                               "step between 4-neighbours of the predicted mask within the window around the pixel, "
                               "(a, b, c) of maximum Gaussian likelihood; then s2' times c(s2'), log c piecewise "
                               "linear in log s2' between the knots and constant beyond; per bin of equal pixel "
                               "count c has mean(m(c s2')) = mean(r_phi^2) over the composite mask, m the wrapped "
                               "normal's second moment, bins pooled where c s2' would decrease; s2_total_n and "
                               "s2_total_d are scaled as s2_phi"},
                              {"interval", interval[i].to_json()},
                              {"fitted_for", infer::RecalibrationFor::OfPrediction(p.attributes(), i).to_json()},
                              {"interval_definition",
                               "quantiles of |r_phi| / sqrt(s2') at the levels: the interval of probability p is "
                               "+- z(p) sqrt(s2'), s2' the raw s2_phi under the height-step model; hsure-eval "
                               "reports its coverage"},
                              {"hsure_version", version()},
                              {"git_commit", git_commit()}};
    dirs.push_back(runs[i].at("dir").get<std::string>());
    fits.push_back(j);
    out[fpp::FringeSet::frequency_name(i, nf)] = j;
  }
  infer::write_recalibration_fits(dirs, fits);
  return out;
}

}  // namespace hsure::eval
