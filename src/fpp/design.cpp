#include "fpp/design.h"

#include <opencv2/imgproc.hpp>

#include <cmath>
#include <functional>
#include <sstream>

#include "fpp/tpu.h"
#include "util/error.h"

namespace hsure::fpp {

namespace {

constexpr int kSupersample = 4;

double alias(double f) { return f - std::round(f); }

std::string fmt(double v, int digits = 3) {
  std::ostringstream s;
  s.precision(digits);
  s << v;
  return s.str();
}

// Pattern value on the camera grid: camera pixel (u, v) sees projector
// coordinates centred on the projector, scaled by the pitch ratio.
cv::Mat sample_at_camera(const FringeSet& set, const SamplingModel& sm,
                         const std::function<double(double, double)>& f) {
  const double s = sm.projector_px_per_camera_px();
  const int W = sm.camera_width * kSupersample, H = sm.camera_height * kSupersample;
  const double cx = 0.5 * (set.projector_width - 1), cy = 0.5 * (set.projector_height - 1);
  cv::Mat fine(H, W, CV_64F);
  fine.forEach<double>([&](double& v, const int* p) {
    const double u = (p[1] + 0.5) / kSupersample - 0.5 - 0.5 * (sm.camera_width - 1);
    const double w = (p[0] + 0.5) / kSupersample - 0.5 - 0.5 * (sm.camera_height - 1);
    v = f(cx + s * u, cy + s * w);
  });
  cv::Mat out;
  cv::resize(fine, out, cv::Size(sm.camera_width, sm.camera_height), 0, 0, cv::INTER_AREA);
  return out;
}

// cv::createHanningWindow returns the square root of the Hann product (a
// sine window with far higher sidelobes), so build the Hann window here.
cv::Mat hann2d(int rows, int cols) {
  auto hann = [](int n) {
    cv::Mat w(n, 1, CV_64F);
    for (int i = 0; i < n; ++i) w.at<double>(i) = 0.5 * (1.0 - std::cos(2.0 * M_PI * i / (n - 1)));
    return w;
  };
  return hann(rows) * hann(cols).t();
}

cv::Mat windowed_dft(const cv::Mat& img, const cv::Mat& window) {
  cv::Mat x = img.mul(window), F;
  cv::dft(x, F, cv::DFT_COMPLEX_OUTPUT);
  return F;
}

}  // namespace

void SamplingModel::Check() const {
  check(camera_pitch_mm > 0 && projector_pitch_mm > 0,
        "sampling.camera_pitch_mm and sampling.projector_pitch_mm must be positive");
  check(camera_width >= 16 && camera_height >= 16, "the camera field must be at least 16 x 16 pixels");
  check(mtf_cycles_per_mm >= 0 && max_phase_gradient >= 0,
        "sampling.mtf_cycles_per_mm and sampling.max_phase_gradient must be >= 0 (0 = not given)");
}

DesignReport analyse_design(const FringeSet& set, const SamplingModel& sm) {
  set.Check();
  sm.Check();
  DesignReport r;
  const double s = sm.projector_px_per_camera_px();
  r.p_term_camera_nyquist = 2.0 * sm.camera_pitch_mm / sm.projector_pitch_mm;
  r.p_min_projector_px = std::max(r.p_term_projector_nyquist, r.p_term_camera_nyquist);
  if (sm.mtf_cycles_per_mm > 0) {
    r.p_term_mtf = 1.0 / (sm.projector_pitch_mm * sm.mtf_cycles_per_mm);
    r.p_min_projector_px = std::max(r.p_min_projector_px, *r.p_term_mtf);
  }
  if (sm.max_phase_gradient > 0) {
    r.p_term_phase_gradient = 3.0 * sm.max_phase_gradient / (2.0 * M_PI);
    r.p_min_projector_px = std::max(r.p_min_projector_px, *r.p_term_phase_gradient);
  }
  r.unwrapping = set.unwrapping;
  r.unwrap_chain_counts = set.unwrap_chain().counts;
  r.unwrap_error_bound_rad = unwrap_error_bound(set);
  r.finest_modulation_period_projector_px = set.phase_length() / set.fringe_counts.front();
  r.finest_carrier_period_projector_px = set.carrier_periods_px.front();
  for (const auto& [what, period] :
       {std::pair<std::string, double>{"modulation", r.finest_modulation_period_projector_px},
        {"carrier", r.finest_carrier_period_projector_px}}) {
    if (period < r.p_min_projector_px)
      r.failures.push_back("p_min bound: the finest " + what + " period " + fmt(period) +
                           " projector px is below p_min = " + fmt(r.p_min_projector_px) + " px by " +
                           fmt(r.p_min_projector_px - period) + " px");
  }

  // Camera-frame frequencies in cycles per camera pixel; the phase axis maps
  // to camera rows when the set's axis is rows (the simulator's convention).
  const bool rows = set.axis == PhaseAxis::Rows;
  const int bins_carrier = rows ? sm.camera_width : sm.camera_height;
  const int bins_phase = rows ? sm.camera_height : sm.camera_width;
  const std::size_t n = set.num_frequencies();
  struct Lobe {
    double fc, fm;
    int group;
  };
  std::vector<Lobe> lobes = {{0.0, 0.0, -1}};
  r.groups.resize(n);
  r.finest_period_camera_px = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < n; ++i) {
    const double fc_raw = s / set.carrier_periods_px[i];
    const double fm_raw = s * set.fringe_counts[i] / set.phase_length();
    auto& g = r.groups[i];
    g.name = FringeSet::frequency_name(i, n);
    g.carrier_cycles_per_px = alias(fc_raw);
    g.modulation_cycles_per_px = alias(fm_raw);
    g.finest_period_camera_px = 1.0 / std::hypot(fc_raw, fm_raw);
    g.sideband_offset_bins = std::abs(g.modulation_cycles_per_px) * bins_phase;
    r.finest_period_camera_px = std::min(r.finest_period_camera_px, g.finest_period_camera_px);
    for (double sx : {1.0, -1.0})
      for (double sy : {0.0, 1.0, -1.0}) lobes.push_back({alias(sx * fc_raw), alias(sy * fm_raw), static_cast<int>(i)});
  }
  if (r.finest_period_camera_px < kMinCameraPeriodPx)
    r.failures.push_back("camera sampling bound: the finest fringe period is " + fmt(r.finest_period_camera_px) +
                         " camera px, below the minimum of " + fmt(kMinCameraPeriodPx) + " px by " +
                         fmt(kMinCameraPeriodPx - r.finest_period_camera_px) +
                         " px: use longer carrier or modulation periods");
  for (std::size_t i = 0; i < n; ++i) {
    double gap = std::numeric_limits<double>::infinity();
    for (const auto& a : lobes) {
      if (a.group != static_cast<int>(i)) continue;
      for (const auto& b : lobes) {
        if (b.group == a.group) continue;
        // Distances wrap around the sampled band, as aliases do.
        const double dx = alias(a.fc - b.fc) * bins_carrier, dy = alias(a.fm - b.fm) * bins_phase;
        gap = std::min(gap, std::hypot(dx, dy));
      }
    }
    r.groups[i].gap_to_other_groups_bins = gap;
    if (gap < kMinLobeGapBins)
      r.failures.push_back("lobe separation bound: the " + r.groups[i].name + " lobes lie " + fmt(gap) +
                           " FFT bins from another lobe, below the " + fmt(kMinLobeGapBins) + " bins needed by " +
                           fmt(kMinLobeGapBins - gap) + " bins (overlapping or aliased carriers)");
  }

  // Measured: spectrum of the camera-sampled pattern and of each term alone.
  const Hfcf hfcf(set);
  const cv::Mat window = hann2d(sm.camera_height, sm.camera_width);
  const cv::Mat total =
      windowed_dft(sample_at_camera(set, sm, [&](double x, double y) { return hfcf.at(x, y); }), window);
  for (std::size_t i = 0; i < n; ++i) {
    const cv::Mat own =
        windowed_dft(sample_at_camera(set, sm, [&](double x, double y) { return hfcf.term(i, x, y); }), window);
    // Band of group i: carrier-axis frequencies within half the distance to
    // the nearest other carrier (or DC), all phase-axis frequencies; both signs.
    const double fc = std::abs(r.groups[i].carrier_cycles_per_px);
    double half = fc;
    for (std::size_t j = 0; j < n; ++j) {
      if (j == i) continue;
      const double fj = std::abs(r.groups[j].carrier_cycles_per_px);
      half = std::min(half, 0.5 * std::abs(fc - fj));
      half = std::min(half, 0.5 * (fc + fj));
    }
    half = std::min(half, 0.5 - fc);
    double e_own = 0, e_other = 0;
    for (int row = 0; row < total.rows; ++row)
      for (int col = 0; col < total.cols; ++col) {
        const int k = rows ? col : row;
        const int len = rows ? total.cols : total.rows;
        const double f = std::abs(alias(static_cast<double>(k) / len));
        if (std::abs(f - fc) > half) continue;
        const cv::Vec2d &o = own.at<cv::Vec2d>(row, col), &t = total.at<cv::Vec2d>(row, col);
        const cv::Vec2d d = t - o;
        e_own += o.dot(o);
        e_other += d.dot(d);
      }
    r.groups[i].crosstalk_db = 10.0 * std::log10(std::max(e_other, 1e-300) / std::max(e_own, 1e-300));
    if (r.groups[i].crosstalk_db > kMaxCrosstalkDb)
      r.failures.push_back("measured crosstalk bound: " + fmt(r.groups[i].crosstalk_db) +
                           " dB of foreign energy in the " + r.groups[i].name + " band, above the " +
                           fmt(kMaxCrosstalkDb) + " dB limit by " + fmt(r.groups[i].crosstalk_db - kMaxCrosstalkDb) +
                           " dB");
  }
  cv::Mat planes[2], mag;
  cv::split(total, planes);
  cv::magnitude(planes[0], planes[1], mag);
  mag += 1.0;
  cv::log(mag, mag);
  mag /= std::log(10.0);
  // Centre DC (fftshift) for display.
  const int cx = mag.cols / 2, cy = mag.rows / 2;
  cv::Mat shifted(mag.size(), mag.type());
  for (int y = 0; y < mag.rows; ++y)
    for (int x = 0; x < mag.cols; ++x)
      shifted.at<double>((y + cy) % mag.rows, (x + cx) % mag.cols) = mag.at<double>(y, x);
  shifted.convertTo(r.spectrum, CV_32F);
  return r;
}

void require_valid_design(const DesignReport& report) {
  if (report.ok()) return;
  std::string msg = "the fringe design is rejected:";
  for (const auto& f : report.failures) msg += "\n  - " + f;
  throw Error(msg);
}

nlohmann::json DesignReport::to_json() const {
  nlohmann::json j;
  j["ok"] = ok();
  j["failures"] = failures;
  j["p_min_projector_px"] = p_min_projector_px;
  j["p_min_terms"] = {
      {"projector_nyquist", p_term_projector_nyquist},
      {"camera_nyquist", p_term_camera_nyquist},
      {"mtf", p_term_mtf ? nlohmann::json(*p_term_mtf) : nlohmann::json(nullptr)},
      {"phase_gradient", p_term_phase_gradient ? nlohmann::json(*p_term_phase_gradient) : nlohmann::json(nullptr)}};
  j["finest_modulation_period_projector_px"] = finest_modulation_period_projector_px;
  j["finest_carrier_period_projector_px"] = finest_carrier_period_projector_px;
  j["finest_period_camera_px"] = finest_period_camera_px;
  j["unwrapping"] = {{"scheme", to_string(unwrapping)},
                     {"chain_fringe_counts", unwrap_chain_counts},
                     {"error_bound_rad", unwrap_error_bound_rad}};
  j["limits"] = {{"min_camera_period_px", kMinCameraPeriodPx},
                 {"min_lobe_gap_bins", kMinLobeGapBins},
                 {"max_crosstalk_db", kMaxCrosstalkDb}};
  for (const auto& g : groups)
    j["groups"].push_back({{"name", g.name},
                           {"carrier_cycles_per_camera_px", g.carrier_cycles_per_px},
                           {"modulation_cycles_per_camera_px", g.modulation_cycles_per_px},
                           {"finest_period_camera_px", g.finest_period_camera_px},
                           {"gap_to_other_groups_bins", g.gap_to_other_groups_bins},
                           {"sideband_offset_bins", g.sideband_offset_bins},
                           {"ftp_sidebands_separable", g.sideband_offset_bins >= kMinLobeGapBins},
                           {"crosstalk_db", g.crosstalk_db}});
  return j;
}

}  // namespace hsure::fpp
