#include "data/mesh.h"

#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <embree3/rtcore.h>

#include <assimp/Importer.hpp>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>
#include <mutex>

#include "util/error.h"

namespace hsure::data {

namespace {

// One Embree device for the process: creating one per mesh would start a
// thread pool per mesh.
RTCDevice device() {
  static RTCDevice d = [] {
    RTCDevice dev = rtcNewDevice(nullptr);
    check(dev != nullptr, "cannot start Embree (rtcNewDevice failed)");
    return dev;
  }();
  return d;
}

}  // namespace

struct TriangleMesh::Embree {
  RTCScene scene = nullptr;
  ~Embree() {
    if (scene) rtcReleaseScene(scene);
  }
};

TriangleMesh::~TriangleMesh() = default;

std::shared_ptr<const TriangleMesh> TriangleMesh::Load(const std::string& path, double scale) {
  check(scale > 0 && std::isfinite(scale), "mesh '" + path + "': scale must be a positive number of mm per unit");
  static std::mutex mutex;
  static std::map<std::pair<std::string, double>, std::shared_ptr<const TriangleMesh>> cache;
  const std::string key_path = std::filesystem::absolute(path).lexically_normal().string();
  std::lock_guard<std::mutex> lock(mutex);
  if (const auto it = cache.find({key_path, scale}); it != cache.end()) return it->second;

  check(std::filesystem::is_regular_file(path), "mesh file '" + path + "' does not exist");
  Assimp::Importer importer;
  const aiScene* s =
      importer.ReadFile(path, aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_PreTransformVertices);
  check(s != nullptr && s->mNumMeshes > 0,
        "cannot read mesh '" + path + "' (" + importer.GetErrorString() + "): use a PLY, OBJ or STL file");
  std::shared_ptr<TriangleMesh> m(new TriangleMesh());
  m->path_ = key_path;
  std::vector<unsigned> index;
  for (unsigned k = 0; k < s->mNumMeshes; ++k) {
    const aiMesh* a = s->mMeshes[k];
    const auto base = static_cast<unsigned>(m->vertices_.size());
    for (unsigned v = 0; v < a->mNumVertices; ++v)
      m->vertices_.emplace_back(static_cast<float>(a->mVertices[v].x * scale),
                                static_cast<float>(a->mVertices[v].y * scale),
                                static_cast<float>(a->mVertices[v].z * scale));
    for (unsigned f = 0; f < a->mNumFaces; ++f) {
      if (a->mFaces[f].mNumIndices != 3) continue;  // points and lines left by the triangulation
      for (unsigned j = 0; j < 3; ++j) index.push_back(base + a->mFaces[f].mIndices[j]);
    }
  }
  m->triangles_ = index.size() / 3;
  check(m->triangles_ > 0, "mesh '" + path + "' has no triangles");
  for (const auto& v : m->vertices_)
    check(std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]),
          "mesh '" + path + "' has a vertex that is not a finite number");
  // Centre in x and y, rest the lowest vertex on z = 0.
  cv::Vec3d lo(1e300, 1e300, 1e300), hi(-1e300, -1e300, -1e300);
  for (const auto& v : m->vertices_)
    for (int c = 0; c < 3; ++c) lo[c] = std::min(lo[c], double(v[c])), hi[c] = std::max(hi[c], double(v[c]));
  const cv::Vec3f shift(static_cast<float>(0.5 * (lo[0] + hi[0])), static_cast<float>(0.5 * (lo[1] + hi[1])),
                        static_cast<float>(lo[2]));
  for (auto& v : m->vertices_) v -= shift;
  m->lo_ = lo - cv::Vec3d(shift);
  m->hi_ = hi - cv::Vec3d(shift);

  m->embree_ = std::make_unique<Embree>();
  m->embree_->scene = rtcNewScene(device());
  RTCGeometry g = rtcNewGeometry(device(), RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vb = static_cast<float*>(
      rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), m->vertices_.size()));
  auto* ib = static_cast<unsigned*>(
      rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), m->triangles_));
  check(vb != nullptr && ib != nullptr, "Embree cannot allocate the buffers of mesh '" + path + "'");
  for (std::size_t v = 0; v < m->vertices_.size(); ++v)
    for (int c = 0; c < 3; ++c) vb[3 * v + c] = m->vertices_[v][c];
  std::copy(index.begin(), index.end(), ib);
  rtcCommitGeometry(g);
  rtcAttachGeometry(m->embree_->scene, g);
  rtcReleaseGeometry(g);
  rtcSetSceneBuildQuality(m->embree_->scene, RTC_BUILD_QUALITY_HIGH);
  rtcCommitScene(m->embree_->scene);
  check(rtcGetDeviceError(device()) == RTC_ERROR_NONE, "Embree failed to build mesh '" + path + "'");
  cache[{key_path, scale}] = m;
  return m;
}

bool TriangleMesh::intersect(const cv::Vec3d& o, const cv::Vec3d& d, double s_max, double& s, cv::Vec3d& n) const {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh;
  rh.ray.org_x = static_cast<float>(o[0]);
  rh.ray.org_y = static_cast<float>(o[1]);
  rh.ray.org_z = static_cast<float>(o[2]);
  rh.ray.dir_x = static_cast<float>(d[0]);
  rh.ray.dir_y = static_cast<float>(d[1]);
  rh.ray.dir_z = static_cast<float>(d[2]);
  // Hits closer than this are the surface a shadow ray leaves from.
  rh.ray.tnear = 1e-4f;
  rh.ray.tfar = static_cast<float>(std::min(s_max, 1e30));
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.flags = 0;
  rh.ray.time = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(embree_->scene, &context, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
  s = rh.ray.tfar;
  n = cv::normalize(cv::Vec3d(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z));
  return true;
}

}  // namespace hsure::data
