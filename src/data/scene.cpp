#include "data/scene.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <random>

#include "util/config.h"
#include "util/error.h"

namespace hsure::data {

namespace {

constexpr double kEps = 1e-7;
constexpr int kFreeformSteps = 96;
constexpr int kBisections = 40;

bool accept(double t, double t_max, double& best) {
  if (t > kEps && t < t_max && t < best) {
    best = t;
    return true;
  }
  return false;
}

double freeform_height(const Primitive& p, double x, double y) {
  const double u = x / p.size[0], v = y / p.size[1], r2 = u * u + v * v;
  if (r2 >= 1.0) return 0.0;
  double g = 0.55;
  for (const auto& b : p.bumps)
    g += b.amp * std::exp(-0.5 * ((u - b.x) * (u - b.x) / (b.sx * b.sx) + (v - b.y) * (v - b.y) / (b.sy * b.sy)));
  const double w = (1.0 - r2) * (1.0 - r2);
  return p.size[2] * w * std::max(0.05, g);
}

double freeform_max_height(const Primitive& p) {
  double g = 0.55;
  for (const auto& b : p.bumps) g += std::max(0.0, b.amp);
  return p.size[2] * g;
}

// Entry and exit of a ray with an axis-aligned box [lo, hi].
bool slab(const cv::Vec3d& o, const cv::Vec3d& d, const cv::Vec3d& lo, const cv::Vec3d& hi, double& t0, double& t1,
          int& axis0, int& axis1) {
  t0 = -std::numeric_limits<double>::infinity();
  t1 = std::numeric_limits<double>::infinity();
  axis0 = axis1 = 0;
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-15) {
      if (o[k] < lo[k] || o[k] > hi[k]) return false;
      continue;
    }
    double a = (lo[k] - o[k]) / d[k], b = (hi[k] - o[k]) / d[k];
    if (a > b) std::swap(a, b);
    if (a > t0) t0 = a, axis0 = k;
    if (b < t1) t1 = b, axis1 = k;
  }
  return t0 <= t1;
}

}  // namespace

bool Primitive::intersect(const Ray& ray, double t_max, Hit& hit) const {
  const cv::Matx33d Rt = R.t();
  const cv::Vec3d o = Rt * (ray.o - t), d = Rt * ray.d;
  double best = hit.t;
  cv::Vec3d n_local;
  bool found = false;
  switch (shape) {
    case Shape::Plane:
      if (std::abs(d[2]) > 1e-15 && accept(-o[2] / d[2], t_max, best)) n_local = {0, 0, 1}, found = true;
      break;
    case Shape::Sphere: {
      const double r = size[0], b = o.dot(d), c = o.dot(o) - r * r, disc = b * b - c;
      if (disc < 0) break;
      const double s = std::sqrt(disc);
      for (double tt : {-b - s, -b + s})
        if (accept(tt, t_max, best)) {
          n_local = (o + tt * d) / r;
          found = true;
          break;
        }
      break;
    }
    case Shape::Cylinder: {
      const double r = size[0], h = size[1];
      const double a = d[0] * d[0] + d[1] * d[1], b = o[0] * d[0] + o[1] * d[1], c = o[0] * o[0] + o[1] * o[1] - r * r;
      if (a > 1e-15) {
        const double disc = b * b - a * c;
        if (disc >= 0) {
          const double s = std::sqrt(disc);
          for (double tt : {(-b - s) / a, (-b + s) / a}) {
            const double z = o[2] + tt * d[2];
            if (std::abs(z) <= h && accept(tt, t_max, best)) {
              const cv::Vec3d p = o + tt * d;
              n_local = {p[0] / r, p[1] / r, 0};
              found = true;
            }
          }
        }
      }
      if (std::abs(d[2]) > 1e-15)
        for (double zc : {-h, h}) {
          const double tt = (zc - o[2]) / d[2];
          const cv::Vec3d p = o + tt * d;
          if (p[0] * p[0] + p[1] * p[1] <= r * r && accept(tt, t_max, best)) {
            n_local = {0, 0, zc > 0 ? 1.0 : -1.0};
            found = true;
          }
        }
      break;
    }
    case Shape::Box: {
      double t0, t1;
      int a0, a1;
      if (!slab(o, d, -size, size, t0, t1, a0, a1)) break;
      if (accept(t0, t_max, best)) {
        n_local = {0, 0, 0};
        n_local[a0] = d[a0] > 0 ? -1.0 : 1.0;
        found = true;
      } else if (accept(t1, t_max, best)) {
        n_local = {0, 0, 0};
        n_local[a1] = d[a1] > 0 ? 1.0 : -1.0;
        found = true;
      }
      break;
    }
    case Shape::Mesh: {
      double s_hit;
      cv::Vec3d n_hit;
      if (mesh->intersect(o, d, std::min(best, t_max), s_hit, n_hit) && accept(s_hit, t_max, best))
        n_local = n_hit, found = true;
      break;
    }
    case Shape::Freeform: {
      const double zmax = freeform_max_height(*this);
      double t0, t1;
      int a0, a1;
      if (!slab(o, d, {-size[0], -size[1], 0.0}, {size[0], size[1], zmax}, t0, t1, a0, a1)) break;
      t0 = std::max(t0, kEps);
      t1 = std::min(t1, std::min(t_max, best));
      if (t0 >= t1) break;
      // Where the surface has faded into its base (< 1 um), the plane below takes the hit,
      // so object labels do not speckle along the footprint's edge.
      const double floor_mm = 1e-3;
      auto above = [&](double tt) {
        const cv::Vec3d p = o + tt * d;
        const double f = freeform_height(*this, p[0], p[1]);
        return f < floor_mm ? 1.0 : p[2] - f;
      };
      double prev_t = t0, prev = above(t0);
      if (prev <= 0) break;  // starts inside: only happens for rays leaving the surface
      for (int k = 1; k <= kFreeformSteps; ++k) {
        const double tt = t0 + (t1 - t0) * k / kFreeformSteps, cur = above(tt);
        if (cur <= 0) {
          double lo = prev_t, hi = tt;
          for (int it = 0; it < kBisections; ++it) {
            const double mid = 0.5 * (lo + hi);
            (above(mid) > 0 ? lo : hi) = mid;
          }
          const double th = 0.5 * (lo + hi);
          if (accept(th, t_max, best)) {
            const cv::Vec3d p = o + th * d;
            const double e = 1e-4 * std::min(size[0], size[1]);
            const double fx =
                (freeform_height(*this, p[0] + e, p[1]) - freeform_height(*this, p[0] - e, p[1])) / (2 * e);
            const double fy =
                (freeform_height(*this, p[0], p[1] + e) - freeform_height(*this, p[0], p[1] - e)) / (2 * e);
            n_local = cv::normalize(cv::Vec3d(-fx, -fy, 1.0));
            found = true;
          }
          break;
        }
        prev_t = tt;
        prev = cur;
      }
      break;
    }
  }
  if (!found) return false;
  hit.t = best;
  cv::Vec3d n = R * n_local;
  if (n.dot(ray.d) > 0) n = -n;
  hit.n = n;
  return true;
}

double Primitive::reflectance(const cv::Vec3d& X) const {
  const cv::Vec3d p = R.t() * (X - t);
  double a = albedo;
  for (const auto& q : patches) {
    const double r = std::hypot(p[0] - q.x, p[1] - q.y);
    // Soft-edged disc: 0.2 mm transition.
    a += q.delta * std::clamp((q.radius - r) / 0.2 + 0.5, 0.0, 1.0);
  }
  a += texture_amplitude * std::sin(texture_k.dot(p) + texture_phase);
  return std::clamp(a, 0.02, 1.0);
}

nlohmann::json Primitive::to_json() const {
  static const char* names[] = {"plane", "sphere", "cylinder", "box", "freeform", "mesh"};
  nlohmann::json j = {{"shape", names[static_cast<int>(shape)]},
                      {"label", label},
                      {"R", {R(0, 0), R(0, 1), R(0, 2), R(1, 0), R(1, 1), R(1, 2), R(2, 0), R(2, 1), R(2, 2)}},
                      {"t", {t[0], t[1], t[2]}},
                      {"size", {size[0], size[1], size[2]}},
                      {"albedo", albedo},
                      {"texture_amplitude", texture_amplitude}};
  if (mesh) j["mesh"] = mesh->path();
  for (const auto& b : bumps) j["bumps"].push_back({b.x, b.y, b.sx, b.sy, b.amp});
  for (const auto& q : patches) j["albedo_patches"].push_back({q.x, q.y, q.radius, q.delta});
  return j;
}

bool Scene::intersect(const Ray& ray, double t_max, Hit& hit) const {
  bool any = false;
  for (std::size_t i = 0; i < objects.size(); ++i)
    if (objects[i].intersect(ray, t_max, hit)) {
      hit.object = static_cast<int>(i);
      any = true;
    }
  return any;
}

bool Scene::occluded(const Ray& ray, double t_max) const {
  for (const auto& o : objects) {
    Hit h;
    if (o.intersect(ray, t_max, h)) return true;
  }
  return false;
}

int Scene::num_labels() const {
  int m = 0;
  for (const auto& o : objects) m = std::max(m, o.label);
  return m + 1;
}

nlohmann::json Scene::to_json() const {
  nlohmann::json j = {{"seed", seed}, {"frame", frame}};
  for (const auto& o : objects) j["objects"].push_back(o.to_json());
  return j;
}

std::uint64_t scene_seed(std::uint64_t global_seed, std::uint64_t index) {
  return mix64(global_seed ^ mix64(index + 0x51ed2701ULL));
}

void SceneConfig::Check() const {
  // Object ids are 8-bit in the truth maps (0 = the plane).
  constexpr int kMaxObjects = 254;
  check(count >= 1, "scenes.count must be at least 1");
  check(min_objects >= 0 && max_objects >= min_objects && max_objects <= kMaxObjects,
        "objects_per_scene must be [min, max] with 0 <= min <= max <= " + std::to_string(kMaxObjects));
  for (double v : {min_size, max_size, min_height_mm, max_height_mm, min_albedo, max_albedo, min_valid_height_mm,
                   max_valid_height_mm, amplitude_threshold, max_plane_tilt_deg, max_texture_amplitude,
                   min_ambient_scale, max_ambient_scale, min_exposure_scale, max_exposure_scale})
    check(std::isfinite(v), "scenes: every value must be a finite number (one is " + std::to_string(v) + ")");
  check(max_texture_amplitude >= 0 && max_texture_amplitude < 1, "max_texture_amplitude must be in [0, 1)");
  check(min_ambient_scale >= 0 && max_ambient_scale >= min_ambient_scale,
        "ambient_scale must be [min, max] with 0 <= min <= max");
  check(min_exposure_scale > 0 && max_exposure_scale >= min_exposure_scale,
        "exposure_scale must be [min, max] with 0 < min <= max");
  double mesh_weights = 0;
  for (const auto& m : meshes) {
    check(!m.file.empty(), "meshes: every entry needs a file");
    check(m.scale > 0 && std::isfinite(m.scale), "meshes: scale of '" + m.file + "' must be > 0 (mm per unit)");
    check(m.weight >= 0 && std::isfinite(m.weight), "meshes: weight of '" + m.file + "' must be >= 0");
    check(m.max_tilt_deg >= 0 && m.max_tilt_deg <= 90, "meshes: max_tilt_deg of '" + m.file + "' must be 0-90");
    mesh_weights += m.weight;
  }
  check(weight_freeform >= 0 && weight_sphere >= 0 && weight_cylinder >= 0 && weight_box_steps >= 0 &&
            weight_freeform + weight_sphere + weight_cylinder + weight_box_steps + mesh_weights > 0,
        "shape_weights and the meshes' weights must be >= 0 and not all 0");
  check(min_size > 0 && max_size >= min_size && max_size < 1.5,
        "object_size must be [min, max] fractions of the field");
  check(min_height_mm > 0 && max_height_mm >= min_height_mm, "object_height_mm must be [min, max] > 0");
  check(min_albedo > 0 && max_albedo <= 1 && max_albedo >= min_albedo, "albedo must be [min, max] in (0, 1]");
  check(max_valid_height_mm > min_valid_height_mm, "valid_height_mm must be [min, max]");
  check(amplitude_threshold >= 0 && amplitude_threshold < 1, "amplitude_threshold must be in [0, 1)");
  check(max_plane_tilt_deg >= 0 && max_plane_tilt_deg < 45, "max_plane_tilt_deg must be in [0, 45)");
}

namespace {

// Every key of a scene file, once, in the file's order: v.value(section, key,
// field) (section "" at the root), v.range(key, min, max) for a [min, max]
// pair, v.meshes(key, parts). The reader and the writer both walk it;
// tests/test_simulator.cpp checks the docs table against the writer's keys.
template <class Config, class V>
void for_each_field(Config& c, V& v) {
  v.value("", "count", c.count);
  v.value("", "seed", c.seed);
  v.range("objects_per_scene", c.min_objects, c.max_objects);
  v.value("shape_weights", "freeform", c.weight_freeform);
  v.value("shape_weights", "sphere", c.weight_sphere);
  v.value("shape_weights", "cylinder", c.weight_cylinder);
  v.value("shape_weights", "box_steps", c.weight_box_steps);
  v.meshes("meshes", c.meshes);
  v.range("object_size", c.min_size, c.max_size);
  v.range("object_height_mm", c.min_height_mm, c.max_height_mm);
  v.value("", "max_plane_tilt_deg", c.max_plane_tilt_deg);
  v.range("albedo", c.min_albedo, c.max_albedo);
  v.value("", "max_albedo_patches", c.max_albedo_patches);
  v.value("", "max_texture_amplitude", c.max_texture_amplitude);
  v.range("ambient_scale", c.min_ambient_scale, c.max_ambient_scale);
  v.range("exposure_scale", c.min_exposure_scale, c.max_exposure_scale);
  v.range("valid_height_mm", c.min_valid_height_mm, c.max_valid_height_mm);
  v.value("", "amplitude_threshold", c.amplitude_threshold);
  v.value("sequence", "rotation_deg_per_frame", c.sequence_rotation_deg);
  v.value("sequence", "translation_mm_per_frame", c.sequence_translation_mm);
}

// The keys of one entry of `meshes`: f(key, field, required).
template <class Part, class F>
void for_each_mesh_field(Part& m, F&& f) {
  f("file", m.file, true);
  f("scale", m.scale, false);
  f("weight", m.weight, false);
  f("max_tilt_deg", m.max_tilt_deg, false);
}

class SceneReader {
 public:
  SceneReader(YamlMap& root, std::string path) : root_(root), sections_(root), path_(std::move(path)) {}

  template <class T>
  void value(const std::string& section, const char* key, T& field) {
    sections_[section].get(key, field);
  }
  template <class T>
  void range(const char* key, T& lo, T& hi) {
    if (!root_.has(key)) return;
    std::vector<double> v;
    root_.require(key, v);
    check(v.size() == 2, "key '" + root_.qualified(key) + "' must be [min, max]");
    lo = static_cast<T>(v[0]);
    hi = static_cast<T>(v[1]);
  }
  void meshes(const char* key, std::vector<MeshPart>& parts) {
    if (!root_.has(key)) return;
    YAML::Node list;
    root_.get(key, list);
    check(list.IsSequence(),
          "scene config '" + path_ + "': '" + key + "' must be a list of {file, scale, weight, max_tilt_deg}");
    for (std::size_t i = 0; i < list.size(); ++i) {
      YamlMap e(list[i], std::string(key) + "[" + std::to_string(i) + "]", path_);
      MeshPart m;
      for_each_mesh_field(m, [&](const char* k, auto& field, bool required) {
        if (required)
          e.require(k, field);
        else
          e.get(k, field);
      });
      e.finish();
      const std::filesystem::path f(m.file);
      if (f.is_relative()) m.file = (std::filesystem::path(path_).parent_path() / f).lexically_normal().string();
      // Read now, so that a bad file stops the command before any scene is rendered.
      TriangleMesh::Load(m.file, m.scale);
      parts.push_back(m);
    }
  }
  void finish() const { sections_.finish(); }

 private:
  YamlMap& root_;
  YamlSections sections_;
  std::string path_;
};

struct SceneWriter {
  YAML::Node n;
  template <class T>
  void value(const std::string& section, const char* key, const T& field) {
    if (section.empty())
      n[key] = field;
    else
      n[section][key] = field;
  }
  template <class T>
  void range(const char* key, const T& lo, const T& hi) {
    YAML::Node r;
    r.push_back(lo);
    r.push_back(hi);
    n[key] = flow_style(r);
  }
  // A mesh's file as an absolute path: the written config may be read from
  // another folder (a dataset's attribute).
  void meshes(const char* key, const std::vector<MeshPart>& parts) {
    for (const auto& m : parts) {
      YAML::Node e;
      for_each_mesh_field(m, [&](const char* k, const auto& field, bool) { e[k] = field; });
      e["file"] = std::filesystem::absolute(m.file).lexically_normal().string();
      n[key].push_back(e);
    }
  }
};

}  // namespace

SceneConfig SceneConfig::Load(const std::string& path, const std::vector<std::string>& overrides) {
  YamlMap root(load_yaml_with_overrides(path, overrides), "", path);
  SceneConfig c;
  SceneReader reader(root, path);
  for_each_field(c, reader);
  reader.finish();
  try {
    c.Check();
  } catch (const Error& e) {
    throw Error("scene config '" + path + "': " + e.what());
  }
  return c;
}

std::string SceneConfig::ToYaml() const {
  SceneWriter writer;
  for_each_field(*this, writer);
  return yaml_text(writer.n);
}

namespace {

cv::Matx33d rot_z(double a) {
  const double c = std::cos(a), s = std::sin(a);
  return cv::Matx33d(c, -s, 0, s, c, 0, 0, 0, 1);
}
cv::Matx33d rot_x(double a) {
  const double c = std::cos(a), s = std::sin(a);
  return cv::Matx33d(1, 0, 0, 0, c, -s, 0, s, c);
}

class Draw {
 public:
  explicit Draw(std::uint64_t seed) : rng_(seed) {}
  double uniform(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng_); }
  int integer(int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng_); }

 private:
  std::mt19937_64 rng_;
};

void dress(Primitive& p, const SceneConfig& c, Draw& r, double extent) {
  p.albedo = r.uniform(c.min_albedo, c.max_albedo);
  const int n = r.integer(0, std::max(0, c.max_albedo_patches));
  for (int k = 0; k < n; ++k)
    p.patches.push_back(
        {r.uniform(-extent, extent), r.uniform(-extent, extent), r.uniform(0.1, 0.4) * extent, r.uniform(-0.3, 0.3)});
  p.texture_amplitude = r.uniform(0.0, c.max_texture_amplitude);
  const double ang = r.uniform(0, 2 * M_PI), k = r.uniform(0.3, 2.0);
  p.texture_k = {k * std::cos(ang), k * std::sin(ang), r.uniform(-0.5, 0.5)};
  p.texture_phase = r.uniform(0, 2 * M_PI);
}

// One object (one or more primitives sharing a label) in the plane's frame.
void add_object(std::vector<Primitive>& out, int label, const SceneConfig& c, Draw& r, double field_mm,
                const cv::Matx33d& plane_R, const cv::Vec3d& centre_local, double yaw) {
  std::vector<double> weights = {c.weight_freeform, c.weight_sphere, c.weight_cylinder, c.weight_box_steps};
  for (const auto& m : c.meshes) weights.push_back(m.weight);
  double total = 0;
  for (double w : weights) total += w;
  double pick = r.uniform(0, total);
  int kind = 0;
  while (kind + 1 < static_cast<int>(weights.size()) && pick >= weights[kind]) pick -= weights[kind++];
  const double extent = 0.5 * field_mm * r.uniform(c.min_size, c.max_size);
  const double height = r.uniform(c.min_height_mm, c.max_height_mm);
  const cv::Matx33d Ry = plane_R * rot_z(yaw);
  auto place = [&](Primitive p, const cv::Vec3d& offset_local) {
    p.label = label;
    p.t = plane_R * (centre_local + offset_local);
    out.push_back(p);
  };
  Primitive p;
  p.R = Ry;
  dress(p, c, r, extent);
  switch (kind) {
    case 0: {  // gypsum-like sculpted free-form surface
      p.shape = Shape::Freeform;
      p.size = {extent, extent * r.uniform(0.6, 1.0), height};
      const int bumps = r.integer(3, 8);
      for (int k = 0; k < bumps; ++k)
        p.bumps.push_back({r.uniform(-0.6, 0.6), r.uniform(-0.6, 0.6), r.uniform(0.12, 0.4), r.uniform(0.12, 0.4),
                           r.uniform(-0.25, 0.45)});
      place(p, {0, 0, 0});
      break;
    }
    case 1: {  // sphere, partly sunk into the plane
      p.shape = Shape::Sphere;
      const double radius = std::min(extent, 0.5 * height + 0.5 * extent);
      p.size = {radius, 0, 0};
      place(p, {0, 0, height - radius});
      break;
    }
    case 2: {  // cylinder lying on the plane
      p.shape = Shape::Cylinder;
      const double radius = std::min(0.5 * height, 0.5 * extent);
      p.size = {radius, extent, 0};
      p.R = Ry * rot_x(M_PI / 2);
      place(p, {0, 0, radius});
      break;
    }
    case 3: {  // box with height steps
      p.shape = Shape::Box;
      const int steps = r.integer(1, 3);
      double base = 0, w = extent, d = extent * r.uniform(0.5, 1.0);
      for (int s = 0; s < steps; ++s) {
        const double h = height / steps;
        Primitive q = p;
        q.size = {w, d, 0.5 * h};
        place(q, {0, 0, base + 0.5 * h});
        base += h;
        w *= r.uniform(0.45, 0.75);
        d *= r.uniform(0.45, 0.75);
      }
      break;
    }
    default: {  // a user's part, turned about the vertical, tilted, its lowest point on the plane
      const MeshPart& part = c.meshes[kind - 4];
      p.shape = Shape::Mesh;
      p.mesh = TriangleMesh::Load(part.file, part.scale);
      const double tilt = r.uniform(0, part.max_tilt_deg) * M_PI / 180.0, dir = r.uniform(0, 2 * M_PI);
      const cv::Matx33d T = rot_z(dir) * rot_x(tilt) * rot_z(-dir);
      double z_min = std::numeric_limits<double>::infinity();
      for (const auto& v : p.mesh->vertices()) z_min = std::min(z_min, (T * cv::Vec3d(v))[2]);
      p.R = Ry * T;
      place(p, {0, 0, -z_min});
      break;
    }
  }
}

Scene scene_with(const SceneConfig& c, double field_mm, std::uint64_t seed, SceneLighting& lighting, int forced_objects,
                 std::vector<std::pair<cv::Vec3d, double>>* placements) {
  Draw r(seed);
  Scene s;
  s.seed = seed;
  lighting.ambient_scale = r.uniform(c.min_ambient_scale, c.max_ambient_scale);
  lighting.exposure_scale = r.uniform(c.min_exposure_scale, c.max_exposure_scale);
  const double tilt = r.uniform(0, c.max_plane_tilt_deg) * M_PI / 180.0, tilt_dir = r.uniform(0, 2 * M_PI);
  const cv::Matx33d plane_R = rot_z(tilt_dir) * rot_x(tilt) * rot_z(-tilt_dir);
  Primitive plane;
  plane.shape = Shape::Plane;
  plane.label = 0;
  plane.R = plane_R;
  dress(plane, c, r, 0.5 * field_mm);
  s.objects.push_back(plane);
  const int n = forced_objects >= 0 ? forced_objects : r.integer(c.min_objects, c.max_objects);
  for (int k = 0; k < n; ++k) {
    const double span = 0.35 * field_mm;
    const cv::Vec3d centre(r.uniform(-span, span), r.uniform(-span, span), 0);
    const double yaw = r.uniform(0, 2 * M_PI);
    if (placements) placements->push_back({centre, yaw});
    add_object(s.objects, k + 1, c, r, field_mm, plane_R, centre, yaw);
  }
  return s;
}

}  // namespace

Scene generate_scene(const SceneConfig& c, double field_mm, std::uint64_t seed, SceneLighting& lighting) {
  c.Check();
  return scene_with(c, field_mm, seed, lighting, -1, nullptr);
}

std::vector<Scene> generate_sequence(const SceneConfig& c, double field_mm, std::uint64_t seed, int frames,
                                     SceneLighting& lighting) {
  c.Check();
  check(frames >= 1, "a sequence needs at least one frame");
  std::vector<std::pair<cv::Vec3d, double>> placements;
  const Scene first = scene_with(c, field_mm, seed, lighting, 2, &placements);
  Draw r(seed ^ 0x5eedULL);
  const double dir = r.uniform(0, 2 * M_PI);
  const cv::Matx33d plane_R = first.objects[0].R;
  std::vector<Scene> out;
  for (int k = 0; k < frames; ++k) {
    Scene s = first;
    s.frame = k;
    const cv::Matx33d spin = plane_R * rot_z(k * c.sequence_rotation_deg * M_PI / 180.0) * plane_R.t();
    const cv::Vec3d pivot = plane_R * placements[1].first;
    const cv::Vec3d shift = plane_R * cv::Vec3d(std::cos(dir), std::sin(dir), 0) * (k * c.sequence_translation_mm);
    for (auto& o : s.objects) {
      if (o.label != 2) continue;
      o.R = spin * o.R;
      o.t = pivot + spin * (o.t - pivot) + shift;
    }
    out.push_back(std::move(s));
  }
  return out;
}

}  // namespace hsure::data
