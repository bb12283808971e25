#include "eval/metrics.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <utility>

#include "util/error.h"

namespace hsure::eval {

namespace {
double mean(const std::vector<double>& v) { return std::accumulate(v.begin(), v.end(), 0.0) / v.size(); }

// The indices of x in ascending order, ties in ascending index: one
// deterministic order for every metric that walks the pixels by a key. A
// stable LSD radix sort of the keys' bits (11 bits a pass, passes where every
// key has the same digit skipped): at the few million pixels of an
// evaluation, comparison sorts spend most of hsure-eval's time.
std::vector<std::size_t> ascending_order(const std::vector<double>& x) {
  const std::size_t n = x.size();
  // Doubles map to unsigned integers of the same order: negative ones have
  // every bit flipped, the others only the sign bit. A NaN (which
  // uncertainty_metrics refuses; spearman does not check) sorts beyond the
  // infinity of its sign instead of breaking the sort.
  std::vector<std::uint64_t> key(n), key_tmp(n);
  std::vector<std::size_t> order(n), order_tmp(n);
  for (std::size_t i = 0; i < n; ++i) {
    std::uint64_t b;
    std::memcpy(&b, &x[i], sizeof b);
    key[i] = (b >> 63) ? ~b : b | (std::uint64_t{1} << 63);
    order[i] = i;
  }
  constexpr int kBits = 11;
  constexpr std::size_t kBuckets = std::size_t{1} << kBits;
  std::vector<std::size_t> count(kBuckets);
  for (int shift = 0; shift < 64; shift += kBits) {
    std::fill(count.begin(), count.end(), 0);
    for (std::size_t i = 0; i < n; ++i) ++count[(key[i] >> shift) & (kBuckets - 1)];
    if (n == 0 || count[(key[0] >> shift) & (kBuckets - 1)] == n) continue;
    std::size_t sum = 0;
    for (auto& c : count) sum += std::exchange(c, sum);
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t dst = count[(key[i] >> shift) & (kBuckets - 1)]++;
      key_tmp[dst] = key[i];
      order_tmp[dst] = order[i];
    }
    key.swap(key_tmp);
    order.swap(order_tmp);
  }
  return order;
}

// Ranks from 1, the average rank for ties; `order` is ascending_order(x).
std::vector<double> ranks(const std::vector<double>& x, const std::vector<std::size_t>& order) {
  std::vector<double> r(x.size());
  for (std::size_t i = 0; i < order.size();) {
    std::size_t j = i;
    while (j + 1 < order.size() && x[order[j + 1]] == x[order[i]]) ++j;
    const double avg = 0.5 * (i + j) + 1.0;
    for (std::size_t k = i; k <= j; ++k) r[order[k]] = avg;
    i = j + 1;
  }
  return r;
}
std::vector<double> ranks(const std::vector<double>& x) { return ranks(x, ascending_order(x)); }

// Mean |r| of what remains after removing the `removed` entries that come first in `order`.
std::vector<double> sparsification_curve(const std::vector<double>& abs_err, const std::vector<std::size_t>& order,
                                         const std::vector<double>& fractions) {
  // Suffix sums: the remaining set after removing the first k of `order`.
  const std::size_t n = order.size();
  std::vector<double> suffix(n + 1, 0.0);
  for (std::size_t k = n; k-- > 0;) suffix[k] = suffix[k + 1] + abs_err[order[k]];
  const double full = suffix[0] / n;
  std::vector<double> out;
  for (double f : fractions) {
    const std::size_t k = static_cast<std::size_t>(std::floor(f * n));
    out.push_back(full > 0 ? (suffix[k] / (n - k)) / full : 0.0);
  }
  return out;
}
}  // namespace

double pearson(const std::vector<double>& x, const std::vector<double>& y) {
  if (x.size() != y.size() || x.size() < 2) throw Error("pearson needs two equal-length series of >= 2");
  const double mx = mean(x), my = mean(y);
  double sxy = 0, sxx = 0, syy = 0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
    syy += (y[i] - my) * (y[i] - my);
  }
  return sxx > 0 && syy > 0 ? sxy / std::sqrt(sxx * syy) : 0.0;
}

double spearman(const std::vector<double>& x, const std::vector<double>& y) { return pearson(ranks(x), ranks(y)); }

nlohmann::json finite_or_null(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

EventProbabilityMetrics event_probability_metrics(const std::vector<double>& probability,
                                                  const std::vector<bool>& event, double threshold) {
  check(probability.size() == event.size(), "event_probability_metrics needs one event flag per probability");
  check(!probability.empty(), "event_probability_metrics needs at least one pixel");
  for (double p : probability) check(p >= 0 && p <= 1, "a probability must lie in [0, 1], got " + std::to_string(p));
  EventProbabilityMetrics m;
  m.n = probability.size();
  m.threshold = threshold;
  std::size_t flagged = 0, flagged_events = 0;
  double sum_p = 0, sum_sq = 0;
  for (std::size_t i = 0; i < m.n; ++i) {
    const double y = event[i] ? 1.0 : 0.0;
    m.events += event[i];
    sum_p += probability[i];
    sum_sq += (probability[i] - y) * (probability[i] - y);
    if (probability[i] > threshold) {
      ++flagged;
      flagged_events += event[i];
    }
  }
  const double n = static_cast<double>(m.n), events = static_cast<double>(m.events);
  m.observed_rate = events / n;
  m.mean_probability = sum_p / n;
  m.brier = sum_sq / n;
  m.flagged = static_cast<double>(flagged) / n;
  m.precision = flagged ? static_cast<double>(flagged_events) / flagged : NAN;
  m.recall = m.events ? static_cast<double>(flagged_events) / events : NAN;
  m.unflagged_rate = flagged < m.n ? static_cast<double>(m.events - flagged_events) / (m.n - flagged) : NAN;
  if (m.events == 0 || m.events == m.n) {
    m.auroc = NAN;
  } else {
    // Mann-Whitney: the events' rank sum (average ranks for ties) less its minimum.
    const std::vector<double> r = ranks(probability);
    double rank_sum = 0;
    for (std::size_t i = 0; i < m.n; ++i)
      if (event[i]) rank_sum += r[i];
    const double negatives = n - events;
    m.auroc = (rank_sum - events * (events + 1) / 2) / (events * negatives);
  }
  return m;
}

nlohmann::json EventProbabilityMetrics::to_json() const {
  return {{"n", n},
          {"events", events},
          {"observed_rate", observed_rate},
          {"mean_probability", mean_probability},
          {"brier", brier},
          {"auroc", finite_or_null(auroc)},
          {"threshold", threshold},
          {"flagged", flagged},
          {"precision", finite_or_null(precision)},
          {"recall", finite_or_null(recall)},
          {"unflagged_rate", finite_or_null(unflagged_rate)}};
}

double normal_quantile(double p) {
  if (!(p > 0 && p < 1)) throw Error("normal_quantile needs 0 < p < 1");
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,  -2.759285104469687e+02,
                             1.383577518672690e+02,  -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                             6.680131188771972e+01, -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                             -2.549732539343734e+00, 4.374664141464968e+00,  2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                             3.754408661907416e+00};
  double x;
  if (p < 0.02425) {
    const double q = std::sqrt(-2 * std::log(p));
    x = (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  } else if (p > 1 - 0.02425) {
    const double q = std::sqrt(-2 * std::log(1 - p));
    x = -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  } else {
    const double q = p - 0.5, r = q * q;
    x = (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
        (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
  }
  const double e = 0.5 * std::erfc(-x / std::sqrt(2.0)) - p;
  const double u = e * std::sqrt(2 * M_PI) * std::exp(x * x / 2);
  return x - u / (1 + x * u / 2);
}

UncertaintyMetrics uncertainty_metrics(const std::vector<double>& r, const std::vector<double>& sigma,
                                       const UncertaintyOptions& o) {
  if (r.size() != sigma.size() || r.size() < 2) throw Error("uncertainty_metrics needs >= 2 pairs");
  for (double s : sigma)
    if (!(s > 0) || !std::isfinite(s)) throw Error("uncertainty_metrics: every sigma must be positive and finite");
  UncertaintyMetrics m;
  const std::size_t n = r.size();
  m.n = n;
  std::vector<double> abs_err(n);
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(r[i])) throw Error("uncertainty_metrics: every residual must be finite");
    abs_err[i] = std::abs(r[i]);
  }
  // One sort per key, shared by the Spearman ranks, the ENCE bins and the sparsification curves.
  const std::vector<std::size_t> by_sigma = ascending_order(sigma), by_error = ascending_order(abs_err);
  m.pearson = pearson(sigma, abs_err);
  m.spearman = pearson(ranks(sigma, by_sigma), ranks(abs_err, by_error));
  double nll = 0;
  std::size_t c1 = 0, c2 = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double s2 = sigma[i] * sigma[i];
    nll += 0.5 * std::log(2 * M_PI * s2) + r[i] * r[i] / (2 * s2);
    c1 += abs_err[i] <= sigma[i];
    c2 += abs_err[i] <= 2 * sigma[i];
  }
  m.nll = nll / n;
  m.coverage_1sigma = static_cast<double>(c1) / n;
  m.coverage_2sigma = static_cast<double>(c2) / n;

  // Reliability of centred intervals: expected p, observed fraction inside +- z_{(1+p)/2} sigma.
  // inside[k]: how many |r| / sigma lie at or below level k's quantile q_k
  // (counted per pixel at its lowest such level, then summed up the levels).
  std::vector<double> q(o.calibration_levels);
  for (int k = 1; k <= o.calibration_levels; ++k)
    q[k - 1] = normal_quantile(0.5 * (1 + static_cast<double>(k) / (o.calibration_levels + 1)));
  std::vector<std::size_t> inside(q.size() + 1, 0);
  for (std::size_t i = 0; i < n; ++i)
    ++inside[static_cast<std::size_t>(std::lower_bound(q.begin(), q.end(), abs_err[i] / sigma[i]) - q.begin())];
  for (std::size_t k = 1; k < inside.size(); ++k) inside[k] += inside[k - 1];
  m.levels.push_back(0.0);
  m.observed.push_back(0.0);
  double sum_abs = 0;
  for (int k = 1; k <= o.calibration_levels; ++k) {
    const double p = static_cast<double>(k) / (o.calibration_levels + 1);
    const double obs = static_cast<double>(inside[k - 1]) / n;
    m.levels.push_back(p);
    m.observed.push_back(obs);
    sum_abs += std::abs(obs - p);
  }
  m.levels.push_back(1.0);
  m.observed.push_back(1.0);
  m.mace = sum_abs / o.calibration_levels;
  for (std::size_t k = 1; k < m.levels.size(); ++k)
    m.miscalibration_area += 0.5 *
                             (std::abs(m.observed[k] - m.levels[k]) + std::abs(m.observed[k - 1] - m.levels[k - 1])) *
                             (m.levels[k] - m.levels[k - 1]);

  // ENCE over equal-count bins of sigma.
  const int bins = std::max(1, std::min<int>(o.ence_bins, static_cast<int>(n)));
  double ence = 0;
  for (int b = 0; b < bins; ++b) {
    const std::size_t lo = n * b / bins, hi = n * (b + 1) / bins;
    double mv = 0, mse = 0;
    for (std::size_t k = lo; k < hi; ++k) {
      mv += sigma[by_sigma[k]] * sigma[by_sigma[k]];
      mse += r[by_sigma[k]] * r[by_sigma[k]];
    }
    const double rmv = std::sqrt(mv / (hi - lo)), rmse = std::sqrt(mse / (hi - lo));
    ence += std::abs(rmv - rmse) / rmv;
  }
  m.ence = ence / bins;

  // Sparsification: remove the most uncertain (model) or the largest errors (oracle) first.
  const std::vector<std::size_t> model_order(by_sigma.rbegin(), by_sigma.rend()),
      oracle_order(by_error.rbegin(), by_error.rend());
  for (int k = 0; k < o.sparsification_steps; ++k)
    m.fractions.push_back(static_cast<double>(k) / o.sparsification_steps);
  m.sparsification = sparsification_curve(abs_err, model_order, m.fractions);
  m.oracle = sparsification_curve(abs_err, oracle_order, m.fractions);
  for (std::size_t k = 1; k < m.fractions.size(); ++k)
    m.ause += 0.5 * ((m.sparsification[k] - m.oracle[k]) + (m.sparsification[k - 1] - m.oracle[k - 1])) *
              (m.fractions[k] - m.fractions[k - 1]);
  return m;
}

nlohmann::json UncertaintyMetrics::to_json() const {
  return {{"n", n},
          {"pearson", pearson},
          {"spearman", spearman},
          {"nll", nll},
          {"coverage_1sigma", coverage_1sigma},
          {"coverage_2sigma", coverage_2sigma},
          {"mace", mace},
          {"miscalibration_area", miscalibration_area},
          {"ence", ence},
          {"ause", ause},
          {"reliability", {{"expected", levels}, {"observed", observed}}},
          {"sparsification", {{"fraction_removed", fractions}, {"model", sparsification}, {"oracle", oracle}}}};
}

namespace {
// Mass of the standard normal in [l, u], from the tail on the side where
// both ends lie so that far images keep their precision.
double normal_mass(double l, double u) {
  if (l >= 0) return 0.5 * (std::erfc(l / M_SQRT2) - std::erfc(u / M_SQRT2));
  if (u <= 0) return 0.5 * (std::erfc(-u / M_SQRT2) - std::erfc(-l / M_SQRT2));
  return 1.0 - 0.5 * (std::erfc(-l / M_SQRT2) + std::erfc(u / M_SQRT2));
}
double normal_density(double t) { return std::exp(-0.5 * t * t) / std::sqrt(2 * M_PI); }
}  // namespace

double wrapped_second_moment(double s2) {
  if (!(s2 >= 0) || !std::isfinite(s2)) throw Error("wrapped_second_moment needs a finite variance >= 0");
  if (s2 < 1.0) {
    // sum over images n of the integral over (-pi, pi] of theta^2 phi_sigma(theta + 2 pi n):
    // with x = theta + 2 pi n = sigma t, (sigma t - c)^2 integrated against phi(t) over [l, u],
    // using int phi = Phi, int t phi = -phi, int t^2 phi = Phi - t phi. |n| > 2 lies beyond 9 sigma.
    const double sigma = std::sqrt(s2);
    if (sigma == 0) return 0;
    double m = 0;
    for (int n = -2; n <= 2; ++n) {
      // An image whose nearer end lies beyond 40 sigma adds exactly 0 in
      // double precision (erfc and the density underflow there): skipped.
      if (n != 0 && (2 * M_PI * std::abs(n) - M_PI) > 40 * sigma) continue;
      const double c = 2 * M_PI * n, l = (c - M_PI) / sigma, u = (c + M_PI) / sigma;
      const double mass = normal_mass(l, u), pl = normal_density(l), pu = normal_density(u);
      m += s2 * (mass - (u * pu - l * pl)) - 2 * sigma * c * (pl - pu) + c * c * mass;
    }
    return m;
  }
  // exp(-k^2 / 2) < 1e-31 beyond k = 12.
  double m = M_PI * M_PI / 3;
  for (int k = 1; k <= 12; ++k) m += 4 * ((k % 2) ? -1.0 : 1.0) * std::exp(-0.5 * k * k * s2) / (k * k);
  return m;
}

namespace {
// m(s) is within 1e-40 of pi^2/3 here: the variance of a uniform phase.
constexpr double kSaturatedVariance = 200.0;
}  // namespace

double fit_variance_scale(const std::vector<double>& residual, const std::vector<double>& s2) {
  if (residual.size() != s2.size() || residual.empty())
    throw Error("fit_variance_scale needs one variance per residual and at least one of each");
  double mean_r2 = 0, mean_s2 = 0, smallest = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < s2.size(); ++i) {
    mean_r2 += residual[i] * residual[i];
    mean_s2 += s2[i];
    smallest = std::min(smallest, s2[i]);
  }
  mean_r2 /= static_cast<double>(s2.size());
  mean_s2 /= static_cast<double>(s2.size());
  if (!(mean_r2 > 0) || !std::isfinite(mean_r2) || !std::isfinite(mean_s2) || !(smallest > 0))
    throw Error("fit_variance_scale needs positive, finite variances and a non-zero residual");
  const auto excess = [&](double c) {  // mean(m(c s2)) - mean(r^2), increasing in c
    double sum = 0;
    for (double v : s2) sum += wrapped_second_moment(c * v);
    return sum / static_cast<double>(s2.size()) - mean_r2;
  };
  // m(x) <= x, so the linear fit mean(r^2) / mean(s2) is a lower bound of
  // the root; as c grows every m(c s2) tends to pi^2 / 3.
  double lo = mean_r2 / mean_s2, hi = lo, f_lo = excess(lo), f_hi = f_lo;
  while (f_hi < 0) {
    // Residuals as large as a uniform phase's (mean square >= pi^2/3, a
    // network that did not learn): no scale reaches them, and the answer is
    // the scale at which every variance is that of a uniform phase.
    if (hi * smallest >= kSaturatedVariance) return hi;
    lo = hi;
    f_lo = f_hi;
    hi *= 2;
    f_hi = excess(hi);
  }
  if (hi == lo) return lo;
  // The root in t = log c, bracketed in [t_lo, t_hi], to a relative 1e-12 in
  // c: regula falsi with the Illinois rule (an end kept twice in a row has
  // its value halved, so both ends close in), about ten passes over the
  // pixels where bisection took forty.
  double t_lo = std::log(lo), t_hi = std::log(hi);
  int kept = 0;  // -1: t_lo moved last, +1: t_hi moved last
  while (t_hi - t_lo > 1e-12) {
    double t = (t_lo * f_hi - t_hi * f_lo) / (f_hi - f_lo);
    if (!(t > t_lo && t < t_hi)) t = 0.5 * (t_lo + t_hi);
    const double f = excess(std::exp(t));
    if (f == 0) return std::exp(t);
    if (f < 0) {
      t_lo = t;
      f_lo = f;
      if (kept == -1) f_hi *= 0.5;
      kept = -1;
    } else {
      t_hi = t;
      f_hi = f;
      if (kept == 1) f_lo *= 0.5;
      kept = 1;
    }
  }
  return std::exp(0.5 * (t_lo + t_hi));
}

fpp::VarianceMap fit_variance_map(const std::vector<double>& residual, const std::vector<double>& s2, int bins) {
  if (residual.size() != s2.size() || residual.empty())
    throw Error("fit_variance_map needs one variance per residual and at least one of each");
  if (bins < 1) throw Error("a variance map needs at least one bin, got " + std::to_string(bins));
  const std::vector<std::size_t> order = ascending_order(s2);
  std::vector<double> r_sorted(order.size()), s2_sorted(order.size());
  for (std::size_t i = 0; i < order.size(); ++i) {
    r_sorted[i] = residual[order[i]];
    s2_sorted[i] = s2[order[i]];
  }
  const std::size_t n = order.size(), nb = std::min<std::size_t>(static_cast<std::size_t>(bins), n);
  // Bin b holds the sorted pixels [edge[b], edge[b + 1]); its knot is their mean variance.
  std::vector<std::size_t> edge(nb + 1);
  for (std::size_t b = 0; b <= nb; ++b) edge[b] = b * n / nb;
  std::vector<double> knot(nb);
  for (std::size_t b = 0; b < nb; ++b)
    knot[b] = std::accumulate(s2_sorted.begin() + edge[b], s2_sorted.begin() + edge[b + 1], 0.0) /
              static_cast<double>(edge[b + 1] - edge[b]);
  // A block is a run of bins [first, last] sharing one scale.
  struct Block {
    std::size_t first, last;
    double scale;
  };
  const auto fit = [&](std::size_t first, std::size_t last) {
    const auto b = static_cast<std::ptrdiff_t>(edge[first]), e = static_cast<std::ptrdiff_t>(edge[last + 1]);
    const std::vector<double> r(r_sorted.begin() + b, r_sorted.begin() + e),
        v(s2_sorted.begin() + b, s2_sorted.begin() + e);
    if (std::all_of(r.begin(), r.end(), [](double x) { return x == 0; })) return 0.0;
    return fit_variance_scale(r, v);
  };
  std::vector<Block> blocks;
  for (std::size_t b = 0; b < nb; ++b) {
    blocks.push_back({b, b, fit(b, b)});
    // Pool while the calibrated variance falls across the last boundary, or
    // either side has no residual to fit a scale to (scale 0).
    while (blocks.size() > 1) {
      const Block &lo = blocks[blocks.size() - 2], &hi = blocks.back();
      if (lo.scale > 0 && hi.scale > 0 && lo.scale * knot[lo.last] <= hi.scale * knot[hi.first]) break;
      const Block merged{lo.first, hi.last, fit(lo.first, hi.last)};
      blocks.pop_back();
      blocks.back() = merged;
    }
  }
  if (!(blocks.front().scale > 0))
    throw Error("fit_variance_map needs positive, finite variances and a non-zero residual");
  fpp::VarianceMap map;
  for (const Block& block : blocks)
    for (std::size_t b = block.first; b <= block.last; ++b) {
      // Bins of equal variance (ties) share a knot.
      if (!map.s2_phi.empty() && !(knot[b] > map.s2_phi.back())) continue;
      map.s2_phi.push_back(knot[b]);
      map.scale.push_back(block.scale);
    }
  map.Check();
  return map;
}

fpp::HeightStepModel fit_height_step_model(const std::vector<double>& residual, const std::vector<double>& s2,
                                           const std::vector<double>& step_mm) {
  const std::size_t n = residual.size();
  check(n > 0 && s2.size() == n && step_mm.size() == n,
        "fit_height_step_model needs one variance and one height step per residual");
  for (std::size_t i = 0; i < n; ++i)
    check(
        s2[i] > 0 && std::isfinite(s2[i]) && step_mm[i] >= 0 && std::isfinite(step_mm[i]) && std::isfinite(residual[i]),
        "fit_height_step_model needs finite residuals, positive variances and non-negative height steps");
  check(std::any_of(residual.begin(), residual.end(), [](double r) { return r != 0; }),
        "fit_height_step_model: every residual is zero, there is no variance to fit");
  fpp::HeightStepModel m;
  std::vector<double> sorted = step_mm;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(n / 2), sorted.end());
  m.g0_mm = sorted[n / 2];
  if (!(m.g0_mm > 0)) m.g0_mm = mean(step_mm);
  const bool with_step = m.g0_mm > 0 && *std::max_element(step_mm.begin(), step_mm.end()) >
                                            *std::min_element(step_mm.begin(), step_mm.end());
  if (!(m.g0_mm > 0)) m.g0_mm = 1;
  const int k = with_step ? 3 : 2;
  std::vector<Eigen::Vector3d> x(n);
  std::vector<double> r2(n);
  for (std::size_t i = 0; i < n; ++i) {
    x[i] = {1.0, std::log(s2[i]), with_step ? std::log(step_mm[i] + m.g0_mm) : 0.0};
    r2[i] = residual[i] * residual[i];
  }
  const auto nll = [&](const Eigen::Vector3d& w) {
    double f = 0;
    for (std::size_t i = 0; i < n; ++i) {
      const double t = w.dot(x[i]);
      f += r2[i] * std::exp(-t) + t;
    }
    return f / static_cast<double>(n);
  };
  // Start at the one scale of maximum likelihood: b = 1, a = log mean(r^2 / s2).
  double start = 0;
  for (std::size_t i = 0; i < n; ++i) start += r2[i] / s2[i];
  Eigen::Vector3d w(std::log(start / static_cast<double>(n)), 1.0, 0.0);
  double f = nll(w);
  for (int iteration = 0; iteration < 100; ++iteration) {
    Eigen::Vector3d grad = Eigen::Vector3d::Zero();
    Eigen::Matrix3d hess = Eigen::Matrix3d::Zero();
    for (std::size_t i = 0; i < n; ++i) {
      const double q = r2[i] * std::exp(-w.dot(x[i]));
      grad += (1 - q) * x[i];
      hess += q * x[i] * x[i].transpose();
    }
    grad /= static_cast<double>(n);
    hess /= static_cast<double>(n);
    Eigen::Vector3d step = Eigen::Vector3d::Zero();
    step.head(k) = hess.topLeftCorner(k, k).ldlt().solve(grad.head(k));
    const double decrease = grad.dot(step);
    if (!(decrease > 1e-15)) break;  // at the minimum to float64 precision
    double alpha = 1;
    Eigen::Vector3d next = w - step;
    double f_next = nll(next);
    while (!(f_next <= f - 1e-4 * alpha * decrease) && alpha > 1e-10) {
      alpha /= 2;
      next = w - alpha * step;
      f_next = nll(next);
    }
    if (!(f_next < f)) break;
    w = next;
    f = f_next;
  }
  m.a = w[0];
  m.b = w[1];
  m.c = w[2];
  m.Check();
  return m;
}

IntervalRecalibration IntervalRecalibration::Fit(const std::vector<double>& residual, const std::vector<double>& sigma,
                                                 int levels) {
  check(residual.size() == sigma.size() && !residual.empty(), "interval recalibration needs one sigma per residual");
  check(levels >= 1, "interval recalibration needs at least one level");
  std::vector<double> z;
  z.reserve(residual.size());
  for (std::size_t i = 0; i < residual.size(); ++i)
    if (sigma[i] > 0 && std::isfinite(sigma[i]) && std::isfinite(residual[i]))
      z.push_back(std::abs(residual[i]) / sigma[i]);
  check(!z.empty(), "interval recalibration: no finite residual with a positive sigma");
  std::sort(z.begin(), z.end());
  IntervalRecalibration r;
  for (int k = 1; k <= levels; ++k) {
    const double p = static_cast<double>(k) / (levels + 1);
    // The smallest z with at least a fraction p of the set at or below it.
    // (The tolerance keeps p * n = 7.0000000001 from skipping a rank.)
    const double rank = std::max(1.0, std::ceil(p * z.size() - 1e-9));
    const std::size_t idx = std::min(z.size() - 1, static_cast<std::size_t>(rank) - 1);
    r.levels.push_back(p);
    r.z.push_back(z[idx]);
  }
  return r;
}

double IntervalRecalibration::multiplier(double p) const {
  check(!levels.empty() && levels.size() == z.size(), "empty interval recalibration");
  if (p <= levels.front()) return z.front();
  if (p >= levels.back()) return z.back();
  const auto it = std::upper_bound(levels.begin(), levels.end(), p);
  const std::size_t k = static_cast<std::size_t>(it - levels.begin());
  const double t = (p - levels[k - 1]) / (levels[k] - levels[k - 1]);
  return z[k - 1] + t * (z[k] - z[k - 1]);
}

nlohmann::json IntervalRecalibration::to_json() const { return {{"levels", levels}, {"z", z}}; }

IntervalRecalibration IntervalRecalibration::FromJson(const nlohmann::json& j) {
  IntervalRecalibration r;
  r.levels = j.at("levels").get<std::vector<double>>();
  r.z = j.at("z").get<std::vector<double>>();
  check(!r.levels.empty() && r.levels.size() == r.z.size(), "interval recalibration: levels and z differ in length");
  for (std::size_t k = 1; k < r.levels.size(); ++k)
    check(r.levels[k] > r.levels[k - 1] && r.z[k] >= r.z[k - 1], "interval recalibration must be increasing");
  return r;
}

double recalibrated_coverage(const IntervalRecalibration& recal, const std::vector<double>& residual,
                             const std::vector<double>& sigma, double p) {
  check(residual.size() == sigma.size() && !residual.empty(), "recalibrated coverage needs one sigma per residual");
  const double k = recal.multiplier(p);
  std::size_t inside = 0;
  for (std::size_t i = 0; i < residual.size(); ++i) inside += std::abs(residual[i]) <= k * sigma[i];
  return static_cast<double>(inside) / residual.size();
}

nlohmann::json recalibrated_interval_metrics(const IntervalRecalibration& recal, const std::vector<double>& residual,
                                             const std::vector<double>& sigma, const UncertaintyOptions& options) {
  double mace = 0;
  for (int k = 1; k <= options.calibration_levels; ++k) {
    const double level = static_cast<double>(k) / (options.calibration_levels + 1);
    mace += std::abs(recalibrated_coverage(recal, residual, sigma, level) - level);
  }
  return {{"coverage_1sigma", recalibrated_coverage(recal, residual, sigma, 0.682689492137)},
          {"coverage_2sigma", recalibrated_coverage(recal, residual, sigma, 0.954499736104)},
          {"mace", mace / options.calibration_levels}};
}

}  // namespace hsure::eval
