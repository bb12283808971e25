#pragma once
// A triangle mesh of the user's part for the simulator (PLY, OBJ, STL and
// the other formats Assimp reads), ray-cast with Embree. Embree is Intel's
// ray-tracing kernel library (Debian libembree-dev): a BVH built once per
// mesh and SIMD traversal, well tested and far faster than a hand-written
// BVH; Assimp (libassimp-dev) reads every common mesh format. Open3D's
// raycasting wraps the same Embree behind a heavier dependency, so Embree is
// used directly.
//
// The mesh is held in its own frame, in millimetres: the model's coordinates
// times `scale`, centred on its bounding box in x and y, its lowest vertex at
// z = 0, so that placing it at a point of the reference plane rests it there.
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace hsure::data {

class TriangleMesh {
 public:
  // Loads (and caches per path and scale: scenes share one mesh) the file.
  // Throws hsure::Error naming the file for a missing, unreadable or empty mesh.
  static std::shared_ptr<const TriangleMesh> Load(const std::string& path, double scale_mm_per_unit);
  ~TriangleMesh();
  TriangleMesh(const TriangleMesh&) = delete;
  TriangleMesh& operator=(const TriangleMesh&) = delete;

  // The nearest hit along o + s d (d a unit vector) with s in (0, s_max):
  // its distance and the triangle's unit normal (unoriented).
  bool intersect(const cv::Vec3d& o, const cv::Vec3d& d, double s_max, double& s, cv::Vec3d& n) const;
  const std::vector<cv::Vec3f>& vertices() const { return vertices_; }
  std::size_t triangles() const { return triangles_; }
  const std::string& path() const { return path_; }
  cv::Vec3d size_mm() const { return hi_ - lo_; }  // bounding box extent

 private:
  TriangleMesh() = default;
  struct Embree;
  std::unique_ptr<Embree> embree_;
  std::vector<cv::Vec3f> vertices_;
  std::size_t triangles_ = 0;
  cv::Vec3d lo_, hi_;
  std::string path_;
};

}  // namespace hsure::data
