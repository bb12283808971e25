#include "fpp/ftp.h"

#include <cmath>

#include "util/error.h"

namespace hsure::fpp {

namespace {

// Signed frequency (cycles per pixel) of DFT bin k of n.
double bin_freq(int k, int n) { return (k <= n / 2 ? k : k - n) / static_cast<double>(n); }

double hann_band(double f, double centre, double half_width) {
  const double d = std::abs(f - centre);
  if (d >= half_width) return 0.0;
  return 0.5 * (1.0 + std::cos(M_PI * d / half_width));
}

cv::Mat tukey(int n, double taper) {
  cv::Mat w(1, n, CV_64F, cv::Scalar(1.0));
  const int edge = std::max(1, static_cast<int>(std::round(taper * n)));
  for (int i = 0; i < edge && i < n; ++i) {
    const double v = 0.5 * (1.0 - std::cos(M_PI * (i + 0.5) / edge));
    w.at<double>(0, i) = v;
    w.at<double>(0, n - 1 - i) = v;
  }
  return w;
}

// Inverse DFT of F multiplied by a separable real window wc(carrier) x wp(phase).
cv::Mat band_pass(const cv::Mat& F, const std::vector<double>& w_cols, const std::vector<double>& w_rows) {
  cv::Mat G(F.size(), F.type());
  for (int y = 0; y < F.rows; ++y)
    for (int x = 0; x < F.cols; ++x) G.at<cv::Vec2d>(y, x) = F.at<cv::Vec2d>(y, x) * (w_rows[y] * w_cols[x]);
  cv::Mat g;
  cv::idft(G, g, cv::DFT_COMPLEX_OUTPUT | cv::DFT_SCALE);
  return g;
}

}  // namespace

void FtpOptions::Check() const {
  check(!carrier_cycles_per_px.empty() && carrier_cycles_per_px.size() == modulation_cycles_per_px.size(),
        "FTP needs one carrier and one modulation frequency per fringe frequency");
  for (std::size_t i = 0; i < carrier_cycles_per_px.size(); ++i)
    check(carrier_cycles_per_px[i] > 0 && carrier_cycles_per_px[i] < 0.5 && modulation_cycles_per_px[i] > 0 &&
              modulation_cycles_per_px[i] < 0.5,
          "FTP frequencies must lie in (0, 0.5) cycles per pixel: check the design");
  check(sideband == 1 || sideband == -1, "FTP sideband must be +1 or -1");
  check(taper >= 0 && taper < 0.5 && search_radius_bins >= 0, "FTP taper must be in [0, 0.5), search radius >= 0");
}

FtpOptions FtpOptions::FromFringeSet(const FringeSet& set, double s) {
  set.Check();
  FtpOptions o;
  o.axis = set.axis;
  for (std::size_t i = 0; i < set.num_frequencies(); ++i) {
    o.carrier_cycles_per_px.push_back(s / set.carrier_periods_px[i]);
    o.modulation_cycles_per_px.push_back(s * set.fringe_counts[i] / set.phase_length());
  }
  return o;
}

FtpOptions FtpOptions::FromCalibration(const FringeSet& set, const Calibration& c) {
  set.Check();
  c.Check();
  // Projector coordinates of the reference-plane points seen by pixels around the centre.
  const cv::Vec4d& pl = c.reference_plane;
  const cv::Vec3d n(pl[0], pl[1], pl[2]), C = c.camera.centre();
  auto seen = [&](double u, double v) {
    const cv::Vec3d d = c.camera.R.t() * (c.camera.K.inv() * cv::Vec3d(u, v, 1));
    const cv::Vec3d X = C + (-(n.dot(C) + pl[3]) / n.dot(d)) * d;
    return c.projector.project(X);
  };
  const double u0 = 0.5 * (c.camera.size.width - 1), v0 = 0.5 * (c.camera.size.height - 1);
  const cv::Point2d du = seen(u0 + 1, v0) - seen(u0 - 1, v0), dv = seen(u0, v0 + 1) - seen(u0, v0 - 1);
  const bool rows = set.axis == PhaseAxis::Rows;
  // Phase along camera rows (v) for a rows axis; the carrier varies along u.
  const double d_phase = rows ? dv.y / 2 : du.x / 2, d_carrier = rows ? du.x / 2 : dv.y / 2;
  FtpOptions o;
  o.axis = set.axis;
  o.sideband = d_phase > 0 ? 1 : -1;
  for (std::size_t i = 0; i < set.num_frequencies(); ++i) {
    o.carrier_cycles_per_px.push_back(std::abs(d_carrier) / set.carrier_periods_px[i]);
    o.modulation_cycles_per_px.push_back(std::abs(d_phase) * set.fringe_counts[i] / set.phase_length());
  }
  return o;
}

FtpResult ftp(const cv::Mat& hfcf, const FtpOptions& o) {
  o.Check();
  check(!hfcf.empty() && hfcf.channels() == 1, "FTP needs a single-channel HFCF frame");
  cv::Mat img;
  hfcf.convertTo(img, CV_64F);
  check(cv::checkRange(img), "the HFCF frame contains NaN or infinite values");
  // Work with the carrier along columns: transpose when the phase runs along columns.
  const bool rows = o.axis == PhaseAxis::Rows;
  if (!rows) img = img.t();
  img -= cv::mean(img)[0];
  if (o.taper > 0) img = img.mul(tukey(img.rows, o.taper).t() * tukey(img.cols, o.taper));
  cv::Mat F;
  cv::dft(img, F, cv::DFT_COMPLEX_OUTPUT);
  const int W = img.cols, H = img.rows;
  const std::size_t n = o.carrier_cycles_per_px.size();

  // Locate carriers on the fy = 0 line (averaging the rows next to it).
  std::vector<double> fc(n);
  for (std::size_t i = 0; i < n; ++i) {
    const int k0 = static_cast<int>(std::round(o.carrier_cycles_per_px[i] * W));
    const int r = static_cast<int>(std::ceil(o.search_radius_bins));
    auto power = [&](int k) {
      k = ((k % W) + W) % W;
      const cv::Vec2d v = F.at<cv::Vec2d>(0, k);
      return v.dot(v);
    };
    int best = k0;
    for (int k = k0 - r; k <= k0 + r; ++k)
      if (k > 0 && k < W / 2 && power(k) > power(best)) best = k;
    const double pm = std::sqrt(power(best - 1)), p0 = std::sqrt(power(best)), pp = std::sqrt(power(best + 1));
    const double denom = pm - 2 * p0 + pp;
    const double delta = std::abs(denom) > 1e-30 ? std::clamp(0.5 * (pm - pp) / denom, -0.5, 0.5) : 0.0;
    fc[i] = (best + delta) / W;
  }

  FtpResult res;
  res.carrier_found_cycles_per_px = fc;
  for (std::size_t i = 0; i < n; ++i) {
    double half_c = fc[i];
    for (std::size_t j = 0; j < n; ++j)
      if (j != i) half_c = std::min(half_c, 0.5 * std::abs(fc[i] - fc[j]));
    half_c = std::max(half_c, 1.0 / W);
    const double fm = o.modulation_cycles_per_px[i] * o.sideband;
    const double half_m = std::max(0.5 * std::abs(fm), 1.0 / H);
    std::vector<double> w_cols(W), w_carrier_rows(H), w_mod_rows(H);
    for (int x = 0; x < W; ++x) w_cols[x] = hann_band(bin_freq(x, W), fc[i], half_c);
    for (int y = 0; y < H; ++y) {
      const double f = bin_freq(y, H);
      w_carrier_rows[y] = hann_band(f, 0.0, half_m);
      w_mod_rows[y] = hann_band(f, fm, half_m);
    }
    const cv::Mat c = band_pass(F, w_cols, w_carrier_rows);
    const cv::Mat m = band_pass(F, w_cols, w_mod_rows);
    cv::Mat phase(H, W, CV_32F), quality(H, W, CV_32F);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const cv::Vec2d &a = m.at<cv::Vec2d>(y, x), &b = c.at<cv::Vec2d>(y, x);
        // a * conj(b)
        const double re = a[0] * b[0] + a[1] * b[1], im = a[1] * b[0] - a[0] * b[1];
        phase.at<float>(y, x) = static_cast<float>(std::atan2(im, re));
        quality.at<float>(y, x) = static_cast<float>(std::hypot(a[0], a[1]));
      }
    res.wrapped.push_back(rows ? phase : cv::Mat(phase.t()));
    res.modulation.push_back(rows ? quality : cv::Mat(quality.t()));
  }
  return res;
}

}  // namespace hsure::fpp
