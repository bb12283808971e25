#include "infer/run_measure.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <exception>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>

#include "data/dataset.h"
#include "data/labels.h"
#include "data/rig.h"
#include "fpp/ftp.h"
#include "fpp/image_io.h"
#include "fpp/ply.h"
#include "infer/prediction.h"
#include "infer/recalibration.h"
#include "util/atomic_file.h"
#include "util/error.h"

namespace fs = std::filesystem;

namespace hsure::infer {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// A small blocking queue between pipeline stages; close() ends both sides.
template <class T>
class BoundedQueue {
 public:
  explicit BoundedQueue(std::size_t capacity) : capacity_(capacity) {}
  bool push(T v) {
    std::unique_lock<std::mutex> l(m_);
    cv_.wait(l, [&] { return closed_ || q_.size() < capacity_; });
    if (closed_) return false;
    q_.push_back(std::move(v));
    cv_.notify_all();
    return true;
  }
  bool pop(T& v) {
    std::unique_lock<std::mutex> l(m_);
    cv_.wait(l, [&] { return closed_ || !q_.empty(); });
    if (q_.empty()) return false;
    v = std::move(q_.front());
    q_.pop_front();
    cv_.notify_all();
    return true;
  }
  void close() {
    std::lock_guard<std::mutex> l(m_);
    closed_ = true;
    cv_.notify_all();
  }

 private:
  std::size_t capacity_;
  std::deque<T> q_;
  bool closed_ = false;
  std::mutex m_;
  std::condition_variable cv_;
};

cv::Mat to_mat(const torch::Tensor& t) {
  const auto c = t.contiguous();
  return cv::Mat(static_cast<int>(c.size(0)), static_cast<int>(c.size(1)), CV_32F, c.data_ptr<float>()).clone();
}

void write_maps(const std::string& dir, const FrameResult& r) {
  const std::size_t nf = r.freq.size();
  auto png = [&](const std::string& name, const cv::Mat& m, const std::string& label) {
    fpp::ColormapOptions o;
    o.label = label;
    fpp::write_colormap_png(dir + "/" + name + ".png", m, o);
  };
  png("height_mm", r.height_mm, "height (mm)");
  png("phase_abs_high", r.phase_abs[0], "absolute phase (rad)");
  std::vector<fpp::PlyScalar> scalars = {{"height_mm", r.height_mm}};
  if (!r.freq[0].s2_phi.empty()) {
    for (std::size_t i = 0; i < nf; ++i) {
      cv::Mat s;
      cv::sqrt(r.freq[i].s2_phi, s);
      png("s_phi_" + fpp::FringeSet::frequency_name(i, nf), s, "s_phi (rad)");
      if (i == 0) scalars.push_back({"s_phi", s});
    }
    png("s_height_mm", r.s_height_mm, "s_height (mm)");
    png("p_order_error", r.p_order_error, "P(order error)");
    scalars.push_back({"s_height_mm", r.s_height_mm});
    scalars.push_back({"p_order_error", r.p_order_error});
  }
  cv::Mat valid = r.mask_pred * 255;
  fpp::write_ply(dir + "/points.ply", r.xyz, valid, scalars);
}

std::string maps_dir(const std::string& out, int scene) {
  char name[32];
  std::snprintf(name, sizeof name, "scene_%05d", scene);
  const fs::path p(out);
  return (p.parent_path() / (p.stem().string() + "_frames") / name).string();
}

}  // namespace

std::string effective_split(const std::string& requested, const std::string& dataset_kind) {
  if (requested != "auto") return requested;
  return dataset_kind == "imported" ? "all" : "test";
}

std::vector<int> select_split(const std::vector<std::uint8_t>& split, const std::string& name) {
  int code = -1;
  if (name == "train")
    code = data::kTrain;
  else if (name == "val")
    code = data::kVal;
  else if (name == "test")
    code = data::kTest;
  else
    check(name == "all", "split must be train, val, test or all, got '" + name + "'");
  std::vector<int> rows;
  for (std::size_t i = 0; i < split.size(); ++i)
    if (code < 0 || split[i] == code) rows.push_back(static_cast<int>(i));
  check(!rows.empty(), "the dataset has no scene in the '" + name + "' split");
  return rows;
}

namespace {

// Where the frames come from: a dataset split or captured images.
struct Source {
  std::vector<int> ids;
  std::string split;  // the dataset split measured (empty for captures)
  cv::Size size;
  fpp::FringeSet fringes;
  fpp::Calibration calib;
  MeasureOptions options;
  std::string dataset;
  std::vector<std::string> files;     // captured frames (empty for a dataset)
  std::function<cv::Mat(int)> frame;  // CV_32F in [0, 1]
};

std::vector<std::string> expand_frames(const std::vector<std::string>& inputs) {
  std::vector<std::string> files;
  for (const auto& in : inputs) {
    if (fs::is_directory(in)) {
      std::vector<std::string> dir;
      for (const auto& e : fs::directory_iterator(in)) {
        const std::string ext = e.path().extension().string();
        if (ext == ".png" || ext == ".tif" || ext == ".tiff") dir.push_back(e.path().string());
      }
      std::sort(dir.begin(), dir.end());
      check(!dir.empty(), "folder '" + in + "' holds no PNG or TIFF frame");
      files.insert(files.end(), dir.begin(), dir.end());
    } else {
      check(fs::is_regular_file(in), "frame '" + in + "' does not exist");
      files.push_back(in);
    }
  }
  check(!files.empty(), "no frame given");
  return files;
}

// The output must not replace anything measure reads: the dataset, the
// captures and their calibration and rig, or any file of the runs.
void check_output_is_not_a_measure_input(const MeasureRequest& q) {
  std::vector<std::string> inputs = {q.data, q.captures.calib, q.captures.rig};
  inputs.insert(inputs.end(), q.captures.frames.begin(), q.captures.frames.end());
  for (const auto& r : q.runs)
    if (fs::is_directory(r))
      for (const auto& e : fs::recursive_directory_iterator(r)) inputs.push_back(e.path().string());
  check_output_is_not_an_input(q.out, inputs);
}

// The frames of a dataset split, the fringe set, calibration and label
// limits the dataset was made with.
Source dataset_source(const MeasureRequest& q) {
  auto ds = std::make_shared<data::DatasetReader>(q.data);
  const auto& info = ds->info();
  Source src;
  src.size = info.size;
  src.fringes = info.fringes;
  src.calib = fpp::calibration_from_yaml(info.calibration_yaml, q.data + ":calibration_yaml");
  data::check_calibration_matches(src.fringes, q.data, src.calib, q.data + ":calibration_yaml");
  src.options.amplitude_threshold = info.labels.amplitude_threshold;
  src.options.min_height_mm = info.labels.min_height_mm;
  src.options.max_height_mm = info.labels.max_height_mm;
  src.split = effective_split(q.split, info.kind);
  src.ids = select_split(ds->split(), src.split);
  src.dataset = fs::absolute(q.data).string();
  src.frame = [ds](int id) { return data::network_input(ds->hfcf(id)); };
  return src;
}

// Captured frames, preprocessed as `hsure-data import` does, with the
// calibration and rig given beside them.
Source capture_source(const MeasureRequest& q) {
  const CaptureInput& c = q.captures;
  check(!c.calib.empty() && !c.rig.empty(), "measuring captured frames needs --calib and --rig");
  check(c.crop == "centre" || c.crop == "none", "--crop must be centre or none");
  Source src;
  src.calib = fpp::load_calibration(c.calib);
  src.fringes = data::RigConfig::Load(c.rig).fringes;
  data::check_calibration_matches(src.fringes, c.rig, src.calib, c.calib);
  check(std::isfinite(c.full_scale) && c.full_scale > 0,
        "--full-scale must be the frames' saturation value (> 0, e.g. 255 for 8-bit frames)");
  check(std::isfinite(c.amplitude_threshold) && c.amplitude_threshold >= 0 && c.amplitude_threshold < 1,
        "--amplitude-threshold is a modulation / full scale in [0, 1)");
  src.size = src.calib.camera.size;
  src.options.amplitude_threshold = c.amplitude_threshold;
  src.options.min_height_mm = c.min_height_mm;
  src.options.max_height_mm = c.max_height_mm;
  src.files = expand_frames(c.frames);
  check_output_is_not_an_input(q.out, src.files);
  for (std::size_t i = 0; i < src.files.size(); ++i) src.ids.push_back(static_cast<int>(i));
  src.frame = [files = src.files, c, size = src.size](int id) {
    const cv::Mat raw = fpp::read_gray_float(files[id]);
    double max_value = 0;
    cv::minMaxLoc(raw, nullptr, &max_value);
    check(max_value <= c.full_scale, "'" + files[id] + "' has values up to " + std::to_string(max_value) +
                                         ", above --full-scale " + std::to_string(c.full_scale) +
                                         ": give the sensor's saturation value (e.g. 4095 for 12-bit frames)");
    const data::Preprocess pre =
        c.crop == "centre" ? data::Preprocess::CentreSquare(raw.size(), size) : data::Preprocess{cv::Rect(), size};
    cv::Mat f = pre.apply(raw);
    f.convertTo(f, CV_8U, 255.0 / c.full_scale);
    return data::network_input(f);
  };
  return src;
}

// The runs measure these frames: one per frequency of the fringe set, in
// order, trained on frames of this size; MC dropout has the passes and the
// dropout it needs.
void check_runs_fit(const std::vector<RunModel>& runs, const Source& src, const MeasureRequest& q) {
  const std::size_t nf = src.fringes.num_frequencies();
  std::vector<std::string> freqs;
  for (std::size_t i = 0; i < nf; ++i) freqs.push_back(fpp::FringeSet::frequency_name(i, nf));
  check_runs(runs, freqs);
  check(runs[0].input_size == std::vector<int64_t>{src.size.height, src.size.width},
        "the runs were trained on " + std::to_string(runs[0].input_size[0]) + "x" +
            std::to_string(runs[0].input_size[1]) + " frames but the input frames are " +
            std::to_string(src.size.height) + "x" + std::to_string(src.size.width));
  check(q.mc_passes == 0 || q.mc_passes >= 2, "MC dropout needs at least 2 passes");
  // A run trained without dropout gives the same output on every pass (no
  // model variance), which is allowed beside others that have it.
  check(q.mc_passes == 0 || std::any_of(runs.begin(), runs.end(),
                                        [](const RunModel& r) { return r.snapshots.back()->options().dropout() > 0; }),
        "--mc-dropout needs networks trained with dropout (model.dropout > 0), but every run given was trained "
        "without: measure without --mc-dropout, or train with dropout");
}

// What the prediction file says about how it was made.
nlohmann::json prediction_attributes(const MeasureRequest& q, const std::vector<RunModel>& runs, const Source& src) {
  nlohmann::json attrs = {{"method", q.name.empty() ? runs[0].kind : q.name},
                          {"kind", runs[0].kind},
                          {"dataset", src.dataset},
                          {"split", q.data.empty() ? "captures" : src.split},
                          {"snapshots", runs[0].snapshots.size()},
                          {"mc_passes", q.mc_passes},
                          {"mc_seed", q.mc_seed},
                          {"ensemble_weights", fpp::to_string(q.ensemble_weights)},
                          {"precision", model::to_string(q.precision)},
                          {"network_path", q.mc_passes > 0 || q.eager ? "eager" : "folded"},
                          {"height_step_recalibration", nlohmann::json::array()},
                          {"variance_recalibration", nlohmann::json::array()}};
  for (const auto& m : src.options.recalibration) {
    attrs["height_step_recalibration"].push_back(height_step_model_json(m.height_step));
    attrs["variance_recalibration"].push_back(variance_map_json(m.map));
  }
  if (!src.files.empty()) attrs["frames"] = src.files;
  for (const auto& r : runs)
    attrs["runs"].push_back({{"dir", fs::absolute(r.dir).string()},
                             {"snapshot_files", r.snapshot_files},
                             {"dropout", r.snapshots.back()->options().dropout()}});
  return attrs;
}

// One batch of frames through the three stages.
struct Batch {
  std::size_t start = 0, end = 0;  // rows [start, end) of the frames measured
  torch::Tensor x;
  std::vector<NetworkOutputs> outs;
};

// Frame b of a batch's network outputs as measure_frame reads them: per
// frequency, per snapshot (or pass), the numerator and denominator means
// and (with a variance head) their log-variances.
struct SnapshotMaps {
  std::vector<std::vector<cv::Mat>> num_mean, den_mean, num_log_s2, den_log_s2;
};
SnapshotMaps frame_maps(const std::vector<NetworkOutputs>& outs, int64_t b) {
  const std::size_t nf = outs.size();
  const bool variance = outs[0].log_s2.defined();
  SnapshotMaps m;
  m.num_mean.resize(nf);
  m.den_mean.resize(nf);
  if (variance) {
    m.num_log_s2.resize(nf);
    m.den_log_s2.resize(nf);
  }
  for (std::size_t i = 0; i < nf; ++i)
    for (int64_t s = 0; s < outs[i].mu.size(0); ++s) {
      m.num_mean[i].push_back(to_mat(outs[i].mu[s][b][0]));
      m.den_mean[i].push_back(to_mat(outs[i].mu[s][b][1]));
      if (variance) {
        m.num_log_s2[i].push_back(to_mat(outs[i].log_s2[s][b][0]));
        m.den_log_s2[i].push_back(to_mat(outs[i].log_s2[s][b][1]));
      }
    }
  return m;
}

// One-time work kept out of the per-frame figures: folding the networks
// (the trained ones released then, where nothing runs them again),
// their oneDNN primitives and reordered weights for the input size, the
// activation buffers (prepare_ensemble, no pass); for --eager and on CUDA
// one pass over zeros. MC dropout is left out: a pass would move the random
// stream its masks come from. Returns the lanes the folded networks run in
// (q.lanes where the setup does not choose).
int prepare_networks(std::vector<RunModel>& runs, const MeasureRequest& q, std::size_t frames, cv::Size size) {
  if (q.mc_passes != 0 || frames == 0) return q.lanes;
  const std::vector<int64_t> shape{static_cast<int64_t>(std::min<std::size_t>(q.batch, frames)), 1, size.height,
                                   size.width};
  // Only MC dropout and eager passes run the trained networks.
  if (!q.eager) release_trained(runs, q.precision);
  if (q.eager || q.device.is_cuda()) {
    // ATen's and cuDNN's kernels are chosen on the first pass.
    run_ensemble(runs, torch::zeros(shape), q.precision, 0, q.eager, q.lanes);
    return q.lanes;
  }
  if (q.tune_lanes) return tune_lanes(runs, torch::zeros(shape), q.precision);
  return prepare_ensemble(runs, shape, q.precision, q.lanes);
}

// The batches starting at 0, step, 2 step, ... below count through decode
// (load), the networks (infer) and post-processing + writing (finish). In
// streaming mode as a pipeline, decode and write on their own threads and
// two batches in flight, the first failure of any stage stopping all;
// otherwise one after another. The same results either way.
void run_stages(std::size_t count, std::size_t step, bool stream, const std::function<Batch(std::size_t)>& load,
                const std::function<void(Batch&)>& infer, const std::function<void(const Batch&)>& finish) {
  if (!stream) {
    for (std::size_t start = 0; start < count; start += step) {
      Batch b = load(start);
      infer(b);
      finish(b);
    }
    return;
  }
  BoundedQueue<Batch> decoded(2), inferred(2);
  std::exception_ptr failure;
  std::mutex failure_mutex;
  auto guard = [&](const std::function<void()>& f) {
    try {
      f();
    } catch (...) {
      std::lock_guard<std::mutex> l(failure_mutex);
      if (!failure) failure = std::current_exception();
      decoded.close();
      inferred.close();
    }
  };
  std::thread reader([&] {
    guard([&] {
      for (std::size_t start = 0; start < count; start += step)
        if (!decoded.push(load(start))) break;
      decoded.close();
    });
  });
  std::thread writer([&] {
    guard([&] {
      Batch b;
      while (inferred.pop(b)) finish(b);
    });
  });
  guard([&] {
    Batch b;
    while (decoded.pop(b)) {
      infer(b);
      if (!inferred.push(std::move(b))) break;
    }
    inferred.close();
  });
  reader.join();
  writer.join();
  if (failure) std::rethrow_exception(failure);
}

}  // namespace

nlohmann::json run_measure(const MeasureRequest& q) {
  nlohmann::json t = {{"load", 0.0}, {"network", 0.0}, {"write", 0.0}};
  StageTimes stages;
  const auto start0 = Clock::now();
  auto t0 = start0;
  check_output_is_not_a_measure_input(q);
  std::vector<RunModel> runs;
  for (const auto& r : q.runs) runs.push_back(load_run(r, q.snapshots, q.device));
  check(!runs.empty(), "measure needs one --run per frequency");
  t["load_runs"] = since(t0);
  Source src = q.data.empty() ? capture_source(q) : dataset_source(q);
  check_runs_fit(runs, src, q);
  src.options.ensemble_weights = q.ensemble_weights;
  if (q.recalibration) {
    t["recalibration_skipped"] = nlohmann::json::array();
    for (const auto& r : runs) {
      std::string skipped;
      src.options.recalibration.push_back(
          read_recalibration(r.dir, RecalibrationFor::Of(r.snapshot_files, q.mc_passes, q.ensemble_weights), &skipped));
      if (!skipped.empty()) t["recalibration_skipped"].push_back(skipped);
    }
  }
  const std::vector<int>& rows = src.ids;
  const std::size_t nf = src.fringes.num_frequencies();
  const bool uncertainty = runs[0].heteroscedastic() || runs[0].snapshots.size() > 1 || q.mc_passes > 0;
  PredictionWriter writer(q.out, static_cast<int>(rows.size()), static_cast<int>(nf), src.size, uncertainty,
                          prediction_attributes(q, runs, src));
  t["load"] = since(t0);
  // MC dropout draws its masks from LibTorch's default generator, which
  // nothing else here draws from once the networks are loaded.
  if (q.mc_passes > 0) torch::manual_seed(q.mc_seed);

  double load_s = 0, network_s = 0, write_s = 0;
  auto load = [&](std::size_t start) {
    const auto t1 = Clock::now();
    Batch b;
    b.start = start;
    b.end = std::min(rows.size(), start + q.batch);
    std::vector<torch::Tensor> frames;
    for (std::size_t k = b.start; k < b.end; ++k) {
      cv::Mat f = src.frame(rows[k]);
      frames.push_back(torch::from_blob(f.data, {1, f.rows, f.cols}, torch::kFloat32).clone());
    }
    // The last batch padded with copies of its last frame (MC dropout aside,
    // whose masks would change): one input size for the whole run, so that
    // the networks' per-size preparation happens once, in the setup.
    if (q.mc_passes == 0)
      while (frames.size() < std::min<std::size_t>(q.batch, rows.size())) frames.push_back(frames.back());
    b.x = torch::stack(frames);
    load_s += since(t1);
    return b;
  };
  // q.lanes (0: auto) until the setup picks the folded networks' lanes.
  int lanes = q.lanes;
  auto infer = [&](Batch& b) {
    const auto t1 = Clock::now();
    b.outs = run_ensemble(runs, b.x, q.precision, q.mc_passes, q.eager, lanes);
    network_s += since(t1);
  };
  bool first_done = false;
  auto finish = [&](const Batch& batch) {
    for (std::size_t k = batch.start; k < batch.end; ++k) {
      const SnapshotMaps m = frame_maps(batch.outs, static_cast<int64_t>(k - batch.start));
      const FrameResult r = measure_frame(m.num_mean, m.den_mean, m.num_log_s2, m.den_log_s2, src.fringes, src.calib,
                                          src.options, &stages);
      const auto t1 = Clock::now();
      writer.write(static_cast<int>(k), rows[k], r);
      if (static_cast<int>(k) < q.maps) write_maps(maps_dir(q.out, rows[k]), r);
      write_s += since(t1);
      if (!first_done) {
        // From the command's start: what a user waits for the first result.
        t["first_frame_latency"] = since(start0);
        first_done = true;
      }
    }
  };
  const auto setup0 = Clock::now();
  lanes = prepare_networks(runs, q, rows.size(), src.size);
  t["setup"] = since(setup0);
  t["lanes"] = lanes;
  const auto wall0 = Clock::now();
  run_stages(rows.size(), static_cast<std::size_t>(q.batch), q.stream, load, infer, finish);
  t["wall"] = since(wall0);
  t["frames_per_second"] = rows.size() / std::max(1e-9, t["wall"].get<double>());
  t["load"] = t["load"].get<double>() + load_s;
  t["network"] = network_s;
  t["write"] = write_s;
  t["streaming"] = q.stream;
  t["uncertainty"] = stages.uncertainty;
  t["unwrapping"] = stages.unwrapping;
  t["triangulation"] = stages.triangulation;
  t0 = Clock::now();
  t["frames"] = rows.size();
  writer.commit(t);
  t["write"] = t["write"].get<double>() + since(t0);
  return t;
}

nlohmann::json run_ftp(const std::string& data, const std::string& requested_split, const std::string& out, int maps) {
  nlohmann::json t = {{"load", 0.0}, {"ftp", 0.0}, {"write", 0.0}};
  StageTimes stages;
  auto t0 = Clock::now();
  check_output_is_not_an_input(out, {data});
  const data::DatasetReader ds(data);
  const auto& info = ds.info();
  const fpp::Calibration calib = fpp::calibration_from_yaml(info.calibration_yaml, data + ":calibration_yaml");
  data::check_calibration_matches(info.fringes, data, calib, data + ":calibration_yaml");
  const fpp::FtpOptions fo = fpp::FtpOptions::FromCalibration(info.fringes, calib);
  MeasureOptions mo;
  // FTP's modulation-lobe magnitude has no absolute scale comparable to the
  // PSP modulation (the composite divides each term's contrast), so its mask
  // is relative: |M_high| at least 10% of its median over the frame.
  mo.amplitude_threshold = 0.1;
  mo.amplitude_all_frequencies = false;
  mo.min_height_mm = info.labels.min_height_mm;
  mo.max_height_mm = info.labels.max_height_mm;
  const std::string split = effective_split(requested_split, info.kind);
  const std::vector<int> rows = select_split(ds.split(), split);
  PredictionWriter writer(
      out, static_cast<int>(rows.size()), static_cast<int>(info.fringes.num_frequencies()), info.size, false,
      {{"method", "ftp"}, {"kind", "ftp"}, {"dataset", fs::absolute(data).string()}, {"split", split}});
  t["load"] = since(t0);
  for (std::size_t k = 0; k < rows.size(); ++k) {
    t0 = Clock::now();
    const cv::Mat frame = ds.hfcf(rows[k]);
    t["load"] = t["load"].get<double>() + since(t0);
    t0 = Clock::now();
    const fpp::FtpResult f = fpp::ftp(frame, fo);
    t["ftp"] = t["ftp"].get<double>() + since(t0);
    std::vector<cv::Mat> amplitude;
    for (const auto& m : f.modulation) {
      std::vector<float> v(m.begin<float>(), m.end<float>());
      std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
      amplitude.push_back(m / std::max(1e-12f, v[v.size() / 2]));
    }
    const FrameResult r = measure_from_phases(f.wrapped, amplitude, info.fringes, calib, mo, &stages);
    t0 = Clock::now();
    writer.write(static_cast<int>(k), rows[k], r);
    if (static_cast<int>(k) < maps) write_maps(maps_dir(out, rows[k]), r);
    t["write"] = t["write"].get<double>() + since(t0);
  }
  t["unwrapping"] = stages.unwrapping;
  t["triangulation"] = stages.triangulation;
  t["frames"] = rows.size();
  writer.commit(t);
  return t;
}

}  // namespace hsure::infer
