#include "data/render.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <limits>

#include "fpp/pattern.h"

namespace hsure::data {

namespace {

double to_unit(std::uint64_t x) { return (static_cast<double>(x >> 11) + 0.5) * (1.0 / 9007199254740992.0); }

cv::Vec3d ray_direction(const fpp::Calibration& c, double u, double v) {
  if (!c.camera.has_distortion()) return cv::normalize(c.camera.R.t() * (c.camera.K.inv() * cv::Vec3d(u, v, 1.0)));
  // A measured calibration's lens: the ray of the undistorted point.
  std::vector<cv::Point2d> in{{u, v}}, out;
  cv::undistortPoints(in, out, cv::Mat(c.camera.K), c.camera.dist);
  return cv::normalize(c.camera.R.t() * cv::Vec3d(out[0].x, out[0].y, 1.0));
}

}  // namespace

cv::Mat projector_radiance(const cv::Mat& pattern_0_255, const Radiometry& q) {
  cv::Mat p;
  pattern_0_255.convertTo(p, CV_32F, 1.0 / 255.0);
  // The projector receives the 8-bit pattern.
  p.forEach<float>([&](float& v, const int*) {
    v = static_cast<float>(std::pow(std::round(v * 255.0) / 255.0, q.projector_gamma));
  });
  if (q.projector_defocus_px > 0) cv::GaussianBlur(p, p, cv::Size(), q.projector_defocus_px, 0, cv::BORDER_REPLICATE);
  return p;
}

cv::Mat expose(const cv::Mat& radiance, const LightTransport& s, const Radiometry& q, const SceneLighting& lighting,
               std::uint64_t key) {
  const cv::Size sensor_size = s.gain.size();
  const int S = q.supersample;
  const double exposure = 255.0 * q.exposure * lighting.exposure_scale;
  const double ambient_dn = 255.0 * q.ambient * lighting.ambient_scale;
  const double e_per_dn = q.full_well_e / 255.0;
  cv::Mat P;
  cv::remap(radiance, P, s.map_x, s.map_y, cv::INTER_LINEAR, cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::Mat dn(sensor_size, CV_32F);
  for (int j = 0; j < sensor_size.height; ++j)
    for (int i = 0; i < sensor_size.width; ++i)
      dn.at<float>(j, i) =
          static_cast<float>(exposure * s.gain.at<float>(j, i) * (P.at<float>(j, i) + q.background) + ambient_dn);
  if (q.camera_defocus_px > 0) cv::GaussianBlur(dn, dn, cv::Size(), q.camera_defocus_px * S, 0, cv::BORDER_REPLICATE);
  cv::Mat frame(sensor_size, CV_8U);
  cv::parallel_for_(cv::Range(0, sensor_size.height), [&](const cv::Range& r) {
    for (int j = r.start; j < r.end; ++j)
      for (int i = 0; i < sensor_size.width; ++i) {
        const std::uint64_t c = mix64(key ^ static_cast<std::uint64_t>(j * sensor_size.width + i));
        const double u1 = to_unit(c), u2 = to_unit(mix64(c)), u3 = to_unit(mix64(c ^ 0xabcdefULL)),
                     u4 = to_unit(mix64(mix64(c)));
        const double lambda = std::max(0.0, double(dn.at<float>(j, i))) * e_per_dn;
        double electrons;
        if (lambda < 30.0) {
          // Inversion of the Poisson CDF.
          double p = std::exp(-lambda), F = p;
          int k = 0;
          while (u1 > F && k < 200) {
            ++k;
            p *= lambda / k;
            F += p;
          }
          electrons = k;
        } else {
          electrons = lambda + std::sqrt(lambda) * std::sqrt(-2.0 * std::log(u1)) * std::cos(2 * M_PI * u2);
        }
        const double read = q.read_noise_dn * std::sqrt(-2.0 * std::log(u3)) * std::cos(2 * M_PI * u4);
        const double value = electrons / e_per_dn + read;
        frame.at<uchar>(j, i) = cv::saturate_cast<uchar>(std::round(value));
      }
  });
  return frame;
}

ProjectorImages make_projector_images(const RigConfig& rig) {
  rig.Check();
  ProjectorImages out;
  out.hfcf = projector_radiance(fpp::Hfcf(rig.fringes).render(), rig.radiometry);
  for (std::size_t i = 0; i < rig.fringes.num_frequencies(); ++i) {
    std::vector<cv::Mat> frames;
    for (const auto& f : fpp::render_psp(rig.fringes, i)) frames.push_back(projector_radiance(f, rig.radiometry));
    out.psp.push_back(frames);
  }
  return out;
}

RenderOutput render_scene(const Scene& scene, const SceneLighting& lighting, const RigConfig& rig,
                          const fpp::Calibration& calib, const ProjectorImages& projector) {
  const Radiometry& q = rig.radiometry;
  const int S = q.supersample;
  const cv::Size out_size = calib.camera.size, sensor_size(out_size.width * S, out_size.height * S);
  const cv::Vec3d cam_centre = calib.camera.centre(), proj_centre = calib.projector.centre();
  const bool rows = calib.axis == fpp::PhaseAxis::Rows;
  const double Wp = calib.projector.size.width, Hp = calib.projector.size.height;

  // A camera ray's surface point, its lighting and projector coordinates.
  struct Trace {
    bool hit = false, lit = false;
    cv::Vec3d X;
    int label = 255;
    double gain = 0, xp = -1, yp = -1;
  };
  auto trace = [&](double u, double v) {
    Trace tr;
    Hit h;
    const Ray ray{cam_centre, ray_direction(calib, u, v)};
    if (!scene.intersect(ray, std::numeric_limits<double>::infinity(), h)) return tr;
    tr.hit = true;
    tr.X = ray.o + h.t * ray.d;
    tr.label = scene.objects[h.object].label;
    const cv::Vec3d to_proj = proj_centre - tr.X;
    const double dist = cv::norm(to_proj);
    const cv::Vec3d l = to_proj / dist;
    const double cosine = h.n.dot(l);
    const cv::Point2d p = calib.projector.project(tr.X);
    const bool in_field = p.x >= 0 && p.y >= 0 && p.x <= Wp - 1 && p.y <= Hp - 1;
    if (cosine <= 0 || !in_field) return tr;
    const Ray shadow_ray{tr.X + 1e-6 * dist * h.n, l};
    if (scene.occluded(shadow_ray, dist)) return tr;
    tr.lit = true;
    tr.gain = scene.objects[h.object].reflectance(tr.X) * cosine;
    tr.xp = p.x;
    tr.yp = p.y;
    return tr;
  };

  LightTransport s;
  s.map_x = cv::Mat(sensor_size, CV_32F);
  s.map_y = cv::Mat(sensor_size, CV_32F);
  s.gain = cv::Mat(sensor_size, CV_32F);
  cv::parallel_for_(cv::Range(0, sensor_size.height), [&](const cv::Range& r) {
    for (int j = r.start; j < r.end; ++j)
      for (int i = 0; i < sensor_size.width; ++i) {
        const Trace t = trace((i + 0.5) / S - 0.5, (j + 0.5) / S - 0.5);
        s.map_x.at<float>(j, i) = static_cast<float>(t.lit ? t.xp : -1.0);
        s.map_y.at<float>(j, i) = static_cast<float>(t.lit ? t.yp : -1.0);
        s.gain.at<float>(j, i) = static_cast<float>(t.lit ? t.gain : 0.0);
      }
  });

  RenderOutput out;
  out.fully_lit = cv::Mat(out_size, CV_8U, cv::Scalar(1));
  for (int v = 0; v < out_size.height; ++v)
    for (int u = 0; u < out_size.width; ++u)
      for (int j = v * S; j < (v + 1) * S && out.fully_lit.at<uchar>(v, u); ++j)
        for (int i = u * S; i < (u + 1) * S; ++i)
          if (s.map_x.at<float>(j, i) < 0) {
            out.fully_lit.at<uchar>(v, u) = 0;
            break;
          }
  GroundTruth& g = out.truth;
  const std::size_t nf = rig.fringes.num_frequencies();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (std::size_t i = 0; i < nf; ++i) g.phase.emplace_back(out_size, CV_32F, cv::Scalar(nan));
  g.projector_coord = cv::Mat(out_size, CV_32F, cv::Scalar(nan));
  g.height_mm = cv::Mat(out_size, CV_32F, cv::Scalar(nan));
  g.object_id = cv::Mat(out_size, CV_8U, cv::Scalar(255));
  g.shadow = cv::Mat(out_size, CV_8U, cv::Scalar(1));
  cv::parallel_for_(cv::Range(0, out_size.height), [&](const cv::Range& r) {
    for (int v = r.start; v < r.end; ++v)
      for (int u = 0; u < out_size.width; ++u) {
        const Trace t = trace(u, v);
        if (!t.hit) continue;
        g.height_mm.at<float>(v, u) = static_cast<float>(calib.height(t.X));
        g.object_id.at<uchar>(v, u) = static_cast<uchar>(t.label);
        if (!t.lit) continue;
        g.shadow.at<uchar>(v, u) = 0;
        const double c = rows ? t.yp : t.xp;
        g.projector_coord.at<float>(v, u) = static_cast<float>(c);
        for (std::size_t k = 0; k < nf; ++k)
          g.phase[k].at<float>(v, u) = static_cast<float>(rig.fringes.phase_at(k, c));
      }
  });

  std::uint64_t frame_index = 0;
  auto expose_next = [&](const cv::Mat& radiance) {
    return expose(radiance, s, q, lighting, mix64(scene.seed ^ mix64(0xf00dULL + frame_index++)));
  };
  out.frames.hfcf = expose_next(projector.hfcf);
  for (const auto& frames : projector.psp) {
    std::vector<cv::Mat> f;
    f.reserve(frames.size());
    for (const auto& r : frames) f.push_back(expose_next(r));
    out.frames.psp.push_back(f);
  }
  return out;
}

}  // namespace hsure::data
