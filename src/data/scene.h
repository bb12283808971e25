#pragma once
// Scenes of the virtual rig: analytic objects on a reference plane, ray-cast
// from the camera. World units mm, z up; the reference plane is z = 0 unless tilted.
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "data/mesh.h"
#include "util/hash.h"

namespace hsure::data {

struct Ray {
  cv::Vec3d o, d;  // d has unit length
};

struct Hit {
  double t = std::numeric_limits<double>::infinity();
  cv::Vec3d n;      // world unit normal facing the ray origin
  int object = -1;  // index into Scene::objects
};

enum class Shape { Plane, Sphere, Cylinder, Box, Freeform, Mesh };

// A Gaussian bump of a free-form surface, in the footprint's normalised coordinates.
struct Bump {
  double x, y, sx, sy, amp;
};
// A disc of different albedo on an object (local x, y), and a smooth texture.
struct AlbedoPatch {
  double x, y, radius, delta;
};

struct Primitive {
  Shape shape = Shape::Plane;
  int label = 0;                       // object label in masks: 0 = reference plane, 1.. = objects
  cv::Matx33d R = cv::Matx33d::eye();  // local -> world rotation
  cv::Vec3d t = {0, 0, 0};             // local origin in world
  // sphere: (r, -, -); cylinder: (r, half length, -) along local z;
  // box: half extents; freeform: footprint semi-axes (a, b) and height h.
  cv::Vec3d size = {1, 1, 1};
  std::vector<Bump> bumps;
  std::shared_ptr<const TriangleMesh> mesh;  // Shape::Mesh: the triangles, in this frame
  double albedo = 0.7;
  std::vector<AlbedoPatch> patches;
  double texture_amplitude = 0.0;
  cv::Vec3d texture_k = {0.5, 0.3, 0.0};  // rad / mm
  double texture_phase = 0.0;

  bool intersect(const Ray& world_ray, double t_max, Hit& hit) const;  // hit.object is left to the caller
  double reflectance(const cv::Vec3d& world_point) const;              // albedo in [0.02, 1]
  nlohmann::json to_json() const;
};

struct Scene {
  std::vector<Primitive> objects;
  std::uint64_t seed = 0;
  int frame = 0;  // index within a sequence
  bool intersect(const Ray& ray, double t_max, Hit& hit) const;
  bool occluded(const Ray& ray, double t_max) const;
  nlohmann::json to_json() const;
  int num_labels() const;
};

// A user's part (a triangle mesh) among the objects a scene draws.
struct MeshPart {
  std::string file;           // PLY, OBJ, STL, ...; a relative path is taken from the scene file's folder
  double scale = 1.0;         // mm per model unit
  double weight = 1.0;        // chosen beside the shape families in proportion to this
  double max_tilt_deg = 0.0;  // tilted from its resting orientation (model z up) by up to this
};

// Random scene generation (configs/scenes/*.yaml).
struct SceneConfig {
  int count = 100;
  std::uint64_t seed = 1;
  int min_objects = 1, max_objects = 4;
  double weight_freeform = 4, weight_sphere = 1, weight_cylinder = 1, weight_box_steps = 1;
  std::vector<MeshPart> meshes;
  double min_size = 0.15, max_size = 0.45;  // footprint, fraction of the camera field
  double min_height_mm = 1.0, max_height_mm = 6.0;
  double max_plane_tilt_deg = 6.0;
  double min_albedo = 0.35, max_albedo = 0.95;
  int max_albedo_patches = 3;
  double max_texture_amplitude = 0.15;
  double min_ambient_scale = 0.5, max_ambient_scale = 2.0;
  double min_exposure_scale = 0.75, max_exposure_scale = 1.1;
  double min_valid_height_mm = -3.0, max_valid_height_mm = 15.0;  // height mask
  double amplitude_threshold = 0.03;                              // modulation / full scale
  double sequence_rotation_deg = 4.0;                             // per frame, moving object
  double sequence_translation_mm = 0.3;                           // per frame, moving object
  void Check() const;
  static SceneConfig Load(const std::string& path, const std::vector<std::string>& overrides = {});
  std::string ToYaml() const;
};

// Scene-level radiometric variation drawn with the geometry.
struct SceneLighting {
  double ambient_scale = 1.0, exposure_scale = 1.0;
};

// Scene i of a dataset: seeds derive from (config seed, i), so any subset of
// scenes can be generated independently and identically.
std::uint64_t scene_seed(std::uint64_t global_seed, std::uint64_t index);
Scene generate_scene(const SceneConfig& config, double field_mm, std::uint64_t seed, SceneLighting& lighting);
// K frames: object 1 stays still, object 2 rotates about its vertical axis and translates.
std::vector<Scene> generate_sequence(const SceneConfig& config, double field_mm, std::uint64_t seed, int frames,
                                     SceneLighting& lighting);

}  // namespace hsure::data
