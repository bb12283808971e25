#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <opencv2/imgproc.hpp>

#include "data/labels.h"
#include "data/render.h"
#include "data/rig.h"
#include "data/scene.h"
#include "doc_keys.h"
#include "scratch_dir.h"
#include "util/error.h"

using namespace hsure;
using namespace hsure::data;

namespace {

const std::string kRig = HSURE_SOURCE_DIR "/configs/rigs/cpu-128.yaml";

Primitive plane_at(double h0) {
  Primitive p;
  p.shape = Shape::Plane;
  p.t = {0, 0, h0};
  p.albedo = 0.8;
  return p;
}

struct Rendered {
  RenderOutput r;
  SceneLabels labels;
};

Rendered render(const Scene& scene, const RigConfig& rig) {
  const fpp::Calibration calib = rig.calibration();
  Rendered out;
  out.r = render_scene(scene, SceneLighting{}, rig, calib, make_projector_images(rig));
  LabelOptions lo;
  out.labels =
      make_labels(out.r.frames.hfcf, out.r.frames.psp, {cv::Rect(), calib.camera.size}, rig.fringes, calib, lo);
  return out;
}

double wrapped_mae(const cv::Mat& n, const cv::Mat& d, const cv::Mat& truth, const cv::Mat& mask) {
  double sum = 0;
  int count = 0;
  for (int y = 0; y < truth.rows; ++y)
    for (int x = 0; x < truth.cols; ++x) {
      if (!mask.at<uchar>(y, x) || !std::isfinite(truth.at<float>(y, x))) continue;
      sum +=
          std::abs(std::remainder(std::atan2(n.at<float>(y, x), d.at<float>(y, x)) - truth.at<float>(y, x), 2 * M_PI));
      ++count;
    }
  return sum / std::max(count, 1);
}

// Independent check of a segment against an axis-aligned box.
bool segment_hits_box(const cv::Vec3d& a, const cv::Vec3d& b, const cv::Vec3d& lo, const cv::Vec3d& hi) {
  double t0 = 1e-9, t1 = 1.0;
  for (int k = 0; k < 3; ++k) {
    const double d = b[k] - a[k];
    if (std::abs(d) < 1e-15) {
      if (a[k] < lo[k] || a[k] > hi[k]) return false;
      continue;
    }
    double u = (lo[k] - a[k]) / d, v = (hi[k] - a[k]) / d;
    if (u > v) std::swap(u, v);
    t0 = std::max(t0, u);
    t1 = std::min(t1, v);
    if (t0 > t1) return false;
  }
  return true;
}

}  // namespace

TEST(Simulator, FlatPlaneGivesTheAnalyticPhaseAndHeight) {
  const RigConfig rig = RigConfig::Load(kRig);
  const fpp::Calibration calib = rig.calibration();
  const double h0 = 2.5;
  Scene scene;
  scene.seed = 3;
  scene.objects.push_back(plane_at(h0));
  const Rendered out = render(scene, rig);
  const GroundTruth& g = out.r.truth;
  double worst_h = 0, worst_phase = 0;
  const cv::Vec3d C = calib.camera.centre();
  for (int v = 0; v < 128; ++v)
    for (int u = 0; u < 128; ++u) {
      // The camera ray through the pixel centre meets z = h0 at C + s dir.
      const cv::Vec3d dir = calib.camera.R.t() * (calib.camera.K.inv() * cv::Vec3d(u, v, 1));
      const cv::Vec3d X = C + ((h0 - C[2]) / dir[2]) * dir;
      const double phase = 2 * M_PI * 32 * calib.projector.project(X).y / 200.0;
      worst_h = std::max(worst_h, std::abs(g.height_mm.at<float>(v, u) - h0));
      worst_phase = std::max(worst_phase, std::abs(g.phase[0].at<float>(v, u) - phase));
    }
  EXPECT_LT(worst_h, 1e-5);
  EXPECT_LT(worst_phase, 1e-4);  // float32 storage of phases up to ~200 rad
  EXPECT_EQ(cv::countNonZero(g.shadow), 0);
  // Labels measured from the rendered, noisy PSP frames agree with the geometry.
  EXPECT_LT(wrapped_mae(out.labels.n_star[0], out.labels.d_star[0], g.phase[0], out.labels.mask), 0.03);
  double sum = 0;
  int n = 0;
  for (int i = 0; i < 128 * 128; ++i)
    if (out.labels.mask.at<uchar>(i)) sum += std::abs(out.labels.height_psp_mm.at<float>(i) - h0), ++n;
  EXPECT_GT(n, 128 * 128 * 0.99);
  EXPECT_LT(sum / n, 0.03);
}

TEST(Simulator, StepObjectHasTheHeightJumpAndTheGeometricShadow) {
  const RigConfig rig = RigConfig::Load(kRig);
  const fpp::Calibration calib = rig.calibration();
  Scene scene;
  scene.seed = 4;
  scene.objects.push_back(plane_at(0.0));
  Primitive box;
  box.shape = Shape::Box;
  box.label = 1;
  box.size = {4, 4, 2};  // top at z = 4 mm
  box.t = {0, 0, 2};
  box.albedo = 0.7;
  scene.objects.push_back(box);
  const Rendered out = render(scene, rig);
  const GroundTruth& g = out.r.truth;

  // Defocus and pixel integration spread fringes about a pixel into the
  // shadow; one pixel in from its edge only ambient light remains.
  cv::Mat shadow_core, top_core;
  cv::erode(g.shadow, shadow_core, cv::Mat::ones(3, 3, CV_8U));
  // Pixels that straddle the box edge mix two heights (and may get a wrong
  // fringe order); the jump is measured two pixels inside the top face.
  cv::erode((g.object_id == 1) & (cv::abs(g.height_mm - 4.0) < 1e-6), top_core, cv::Mat::ones(5, 5, CV_8U));
  double max_h = 0;
  int top = 0, agree = 0, plane_px = 0, shadow_px = 0, shadow_masked = 0;
  double top_err = 0, plane_err = 0;
  for (int v = 0; v < 128; ++v)
    for (int u = 0; u < 128; ++u) {
      const float h = g.height_mm.at<float>(v, u);
      max_h = std::max(max_h, double(h));
      const bool valid = out.labels.mask.at<uchar>(v, u);
      if (top_core.at<uchar>(v, u) && valid) {
        ++top;
        top_err += std::abs(out.labels.height_psp_mm.at<float>(v, u) - 4.0);
      }
      if (g.object_id.at<uchar>(v, u) != 0) continue;
      ++plane_px;
      const cv::Vec3d dir = calib.camera.R.t() * (calib.camera.K.inv() * cv::Vec3d(u, v, 1));
      const cv::Vec3d C = calib.camera.centre(), X = C + (-C[2] / dir[2]) * dir;
      const bool expected = segment_hits_box(X, calib.projector.centre(), {-4, -4, 0}, {4, 4, 4});
      const bool shadow = g.shadow.at<uchar>(v, u) != 0;
      agree += expected == shadow;
      if (shadow_core.at<uchar>(v, u)) {
        ++shadow_px;
        shadow_masked += !valid;
      } else if (!shadow && valid) {
        plane_err += std::abs(out.labels.height_psp_mm.at<float>(v, u));
      }
    }
  EXPECT_NEAR(max_h, 4.0, 1e-5);
  ASSERT_GT(top, 500);
  EXPECT_LT(top_err / top, 0.05);
  EXPECT_LT(plane_err / plane_px, 0.05);
  // The projector sits on the -y side: a strip behind the box (+y) is dark.
  EXPECT_GT(shadow_px, 100);
  EXPECT_EQ(agree, plane_px);
  EXPECT_GE(shadow_masked, 0.95 * shadow_px);
}

TEST(Simulator, PspLabelErrorFallsWithMoreStepsAndLessNoise) {
  Scene scene;
  scene.seed = 5;
  scene.objects.push_back(plane_at(1.0));
  auto mae = [&](const std::vector<std::string>& overrides) {
    const RigConfig rig = RigConfig::Load(kRig, overrides);
    const Rendered out = render(scene, rig);
    return wrapped_mae(out.labels.n_star[0], out.labels.d_star[0], out.r.truth.phase[0], out.labels.mask);
  };
  const double m3 = mae({"fringes.psp_steps=[3, 3, 3]"}), m6 = mae({"fringes.psp_steps=[6, 6, 6]"}),
               m12 = mae({"fringes.psp_steps=[12, 12, 12]"});
  std::printf("PSP high wrapped MAE vs steps: M=3 %.4f  M=6 %.4f  M=12 %.4f rad\n", m3, m6, m12);
  EXPECT_GT(m3, 1.1 * m6);
  EXPECT_GT(m6, 1.1 * m12);
  const double quiet = mae({"radiometry.full_well_e=32000", "radiometry.read_noise_dn=0.2"}),
               noisy = mae({"radiometry.full_well_e=2000", "radiometry.read_noise_dn=2.0"});
  std::printf("PSP high wrapped MAE vs noise: quiet %.4f noisy %.4f rad\n", quiet, noisy);
  EXPECT_GT(noisy, 1.5 * quiet);
}

TEST(Simulator, RandomScenesAreReproducibleFromTheirSeed) {
  SceneConfig c;
  SceneLighting l1, l2;
  const Scene a = generate_scene(c, 23.0, scene_seed(1, 7), l1), b = generate_scene(c, 23.0, scene_seed(1, 7), l2);
  EXPECT_EQ(a.to_json().dump(), b.to_json().dump());
  EXPECT_NE(a.to_json().dump(), generate_scene(c, 23.0, scene_seed(1, 8), l1).to_json().dump());
  EXPECT_GE(a.num_labels(), 2);
}

TEST(Simulator, SequenceKeepsOneObjectStillAndMovesTheOther) {
  const RigConfig rig = RigConfig::Load(kRig);
  SceneConfig c;
  c.weight_sphere = c.weight_cylinder = c.weight_box_steps = 0;  // two free-form objects
  SceneLighting l;
  const auto frames = generate_sequence(c, 23.0, 11, 3, l);
  ASSERT_EQ(frames.size(), 3u);
  const fpp::Calibration calib = rig.calibration();
  const auto proj = make_projector_images(rig);
  const GroundTruth g0 = render_scene(frames[0], l, rig, calib, proj).truth;
  const GroundTruth g2 = render_scene(frames[2], l, rig, calib, proj).truth;
  cv::Mat still0 = g0.object_id == 1, still2 = g2.object_id == 1, moving0 = g0.object_id == 2,
          moving2 = g2.object_id == 2;
  ASSERT_GT(cv::countNonZero(still0), 50);
  ASSERT_GT(cv::countNonZero(moving0), 50);
  // Occlusion by the moving object may hide part of the still one, never move it.
  cv::Mat still_both = still0 & still2, moved = moving0 ^ moving2;
  EXPECT_GT(cv::countNonZero(still_both), 0.9 * cv::countNonZero(still0));
  EXPECT_GT(cv::countNonZero(moved), 20);
  for (int i = 0; i < 128 * 128; ++i)
    if (still_both.at<uchar>(i)) {
      ASSERT_EQ(g0.height_mm.at<float>(i), g2.height_mm.at<float>(i));
    }
}

TEST(Simulator, HeterodyneSetsAreLabelledWithTheirAbsolutePhases) {
  // Close fringe counts 32, 29 and 27 on the 200 px phase axis (periods of
  // 6.25, 6.90 and 7.41 px): beats of 3 periods and then 1.
  RigConfig rig = RigConfig::Load(kRig);
  rig.fringes.unwrapping = fpp::Unwrapping::Heterodyne;
  rig.fringes.fringe_counts = {32, 29, 27};
  const fpp::Calibration calib = rig.calibration();
  Scene scene;
  scene.seed = 6;
  scene.objects.push_back(plane_at(1.0));
  Primitive sphere;
  sphere.shape = Shape::Sphere;
  sphere.label = 1;
  sphere.size = {3, 3, 3};
  sphere.t = {1, -1, 1.0};
  sphere.albedo = 0.7;
  scene.objects.push_back(sphere);
  const Rendered out = render(scene, rig);
  const GroundTruth& g = out.r.truth;
  // Every frequency's absolute phase from PSP + heterodyne TPU, against the
  // geometry, away from the sphere's outline (mixed pixels).
  cv::Mat edge;
  cv::morphologyEx(g.object_id, edge, cv::MORPH_GRADIENT, cv::Mat::ones(5, 5, CV_8U));
  for (std::size_t i = 0; i < 3; ++i) {
    int n = 0, errors = 0;
    for (int k = 0; k < 128 * 128; ++k) {
      if (!out.labels.mask.at<uchar>(k) || edge.at<uchar>(k)) continue;
      ++n;
      errors += !(std::abs(out.labels.phase_psp[i].at<float>(k) - g.phase[i].at<float>(k)) < M_PI);
    }
    EXPECT_GT(n, 128 * 128 * 0.8) << i;
    EXPECT_EQ(errors, 0) << "frequency " << i;
  }
}

namespace {

// The 12 triangles of the box [-a, a] x [-b, b] x [0, h], outward normals.
std::vector<std::array<cv::Vec3d, 3>> box_triangles(double a, double b, double h) {
  const cv::Vec3d c[8] = {{-a, -b, 0}, {a, -b, 0}, {a, b, 0}, {-a, b, 0},
                          {-a, -b, h}, {a, -b, h}, {a, b, h}, {-a, b, h}};
  const int f[12][3] = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                        {1, 2, 6}, {1, 6, 5}, {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}};
  std::vector<std::array<cv::Vec3d, 3>> out;
  for (const auto& t : f) out.push_back({c[t[0]], c[t[1]], c[t[2]]});
  return out;
}

// Moller-Trumbore in double precision: the distance along o + s d, or -1.
double ray_triangle(const cv::Vec3d& o, const cv::Vec3d& d, const std::array<cv::Vec3d, 3>& t) {
  const cv::Vec3d e1 = t[1] - t[0], e2 = t[2] - t[0], p = d.cross(e2);
  const double det = e1.dot(p);
  if (std::abs(det) < 1e-14) return -1;
  const cv::Vec3d q = o - t[0];
  const double u = q.dot(p) / det, v = d.dot(q.cross(e1)) / det;
  if (u < 0 || v < 0 || u + v > 1) return -1;
  const double s = e2.dot(q.cross(e1)) / det;
  return s > 0 ? s : -1;
}

// The same box as ASCII STL.
std::string box_stl(double a, double b, double h) {
  std::ostringstream s;
  s << "solid box\n";
  for (const auto& t : box_triangles(a, b, h)) {
    const cv::Vec3d n = cv::normalize((t[1] - t[0]).cross(t[2] - t[0]));
    s << "facet normal " << n[0] << " " << n[1] << " " << n[2] << "\nouter loop\n";
    for (const auto& c : t) s << "vertex " << c[0] << " " << c[1] << " " << c[2] << "\n";
    s << "endloop\nendfacet\n";
  }
  s << "endsolid box\n";
  return s.str();
}

const std::filesystem::path kScratch = hsure::test::scratch_dir("hsure_sim");
std::string write_temp(const std::string& name, const std::string& text) {
  std::filesystem::create_directories(kScratch);
  const auto path = kScratch / name;
  std::ofstream(path) << text;
  return path.string();
}

}  // namespace

TEST(Simulator, AMeshRendersLikeTheAnalyticShapeItTriangulates) {
  // A box as 12 triangles (Embree) against the analytic box, turned by 30
  // degrees: the same heights, objects and shadows, but for pixels whose
  // centre falls within float rounding of an edge.
  const RigConfig rig = RigConfig::Load(kRig);
  const std::string stl = write_temp("box.stl", box_stl(4, 3, 4));
  const cv::Matx33d yaw(std::cos(0.5), -std::sin(0.5), 0, std::sin(0.5), std::cos(0.5), 0, 0, 0, 1);
  Scene analytic, meshed;
  analytic.seed = meshed.seed = 4;
  analytic.objects.push_back(plane_at(0.0));
  meshed.objects.push_back(plane_at(0.0));
  Primitive box;
  box.shape = Shape::Box;
  box.label = 1;
  box.size = {4, 3, 2};
  box.R = yaw;
  box.t = {1, -1, 2};
  box.albedo = 0.7;
  analytic.objects.push_back(box);
  Primitive mesh = box;
  mesh.shape = Shape::Mesh;
  mesh.mesh = TriangleMesh::Load(stl, 1.0);
  mesh.t = {1, -1, 0};  // the mesh frame rests on its lowest point
  meshed.objects.push_back(mesh);
  EXPECT_EQ(mesh.mesh->triangles(), 12u);
  EXPECT_EQ(TriangleMesh::Load(stl, 1.0), mesh.mesh);  // loaded once
  const fpp::Calibration calib = rig.calibration();
  const auto proj = make_projector_images(rig);
  const GroundTruth a = render_scene(analytic, SceneLighting{}, rig, calib, proj).truth;
  const GroundTruth m = render_scene(meshed, SceneLighting{}, rig, calib, proj).truth;
  int differ = 0, on_box = 0;
  double worst = 0;
  for (int v = 0; v < 128; ++v)
    for (int u = 0; u < 128; ++u) {
      const bool same = a.object_id.at<uchar>(v, u) == m.object_id.at<uchar>(v, u) &&
                        a.shadow.at<uchar>(v, u) == m.shadow.at<uchar>(v, u);
      differ += !same;
      if (!same) continue;
      on_box += a.object_id.at<uchar>(v, u) == 1;
      worst = std::max(worst, double(std::abs(a.height_mm.at<float>(v, u) - m.height_mm.at<float>(v, u))));
    }
  // And against a brute-force ray cast of the same triangles in double
  // precision: the truth height of every pixel that sees the mesh.
  std::vector<std::array<cv::Vec3d, 3>> world;
  for (auto t : box_triangles(4, 3, 4)) {
    for (auto& c : t) c = yaw * c + cv::Vec3d(1, -1, 0);
    world.push_back(t);
  }
  double worst_brute = 0;
  for (int v = 0; v < 128; ++v)
    for (int u = 0; u < 128; ++u) {
      if (m.object_id.at<uchar>(v, u) != 1) continue;
      const cv::Vec3d o = calib.camera.centre();
      const cv::Vec3d d = cv::normalize(calib.camera.R.t() * (calib.camera.K.inv() * cv::Vec3d(u, v, 1)));
      double best = 1e30;
      for (const auto& t : world)
        if (const double s = ray_triangle(o, d, t); s > 0) best = std::min(best, s);
      ASSERT_LT(best, 1e29) << "pixel " << u << "," << v << " sees the mesh in the render but not by brute force";
      worst_brute = std::max(worst_brute, std::abs((o + best * d)[2] - m.height_mm.at<float>(v, u)));
    }
  EXPECT_LT(worst_brute, 1e-4) << worst_brute;
  EXPECT_GT(on_box, 1400);

  // An open mesh (the box without its lid: holes and boundary edges) is
  // rendered as the surfaces it has: rays through the opening see its
  // inside, the bottom at the plane's height.
  auto tris = box_triangles(4, 3, 4);
  tris.erase(tris.begin() + 2, tris.begin() + 4);
  std::string stl_open = "solid open\n";
  for (const auto& t : tris) {
    stl_open += "facet normal 0 0 0\nouter loop\n";
    for (const auto& c : t)
      stl_open += "vertex " + std::to_string(c[0]) + " " + std::to_string(c[1]) + " " + std::to_string(c[2]) + "\n";
    stl_open += "endloop\nendfacet\n";
  }
  stl_open += "endsolid open\n";
  Scene open_scene = meshed;
  open_scene.objects[1].mesh = TriangleMesh::Load(write_temp("open.stl", stl_open), 1.0);
  EXPECT_EQ(open_scene.objects[1].mesh->triangles(), 10u);
  const GroundTruth o = render_scene(open_scene, SceneLighting{}, rig, calib, proj).truth;
  int inside = 0;
  for (int v = 0; v < 128; ++v)
    for (int u = 0; u < 128; ++u)
      if (o.object_id.at<uchar>(v, u) == 1) {
        EXPECT_LE(o.height_mm.at<float>(v, u), 4.0 + 1e-4);
        inside += o.height_mm.at<float>(v, u) < 1e-3;
      }
  EXPECT_GT(inside, 500);
  EXPECT_LE(differ, 3) << differ;
  EXPECT_LT(worst, 1e-3) << worst;  // mm; Embree intersects in float
  std::printf("mesh vs analytic box: %d of %d box pixels differ, worst height difference %.2g mm (brute force %.2g)\n",
              differ, on_box, worst, worst_brute);
}

TEST(Simulator, ScenesDrawTheUsersMeshesRestingOnThePlane) {
  const std::string dir = std::filesystem::temp_directory_path() / ("hsure_sim_mesh_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir + "/parts");
  std::ofstream(dir + "/parts/tetra.obj")
      << "v 0 0 10\nv 10 0 10\nv 0 10 10\nv 0 0 20\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
  std::ofstream(dir + "/scenes.yaml")
      << "count: 4\nobjects_per_scene: [2, 2]\nmax_plane_tilt_deg: 0\n"
         "shape_weights: {freeform: 0, sphere: 0, cylinder: 0, box_steps: 0}\n"
         "meshes:\n  - {file: parts/tetra.obj, scale: 0.5, weight: 1, max_tilt_deg: 20}\n";
  // A scene file without meshes draws none.
  EXPECT_TRUE(SceneConfig::Load(HSURE_SOURCE_DIR "/configs/scenes/demo.yaml").meshes.empty());
  const SceneConfig c = SceneConfig::Load(dir + "/scenes.yaml");
  ASSERT_EQ(c.meshes.size(), 1u);
  EXPECT_EQ(std::filesystem::path(c.meshes[0].file).filename(), "tetra.obj");
  // The effective configuration names the file absolutely and reads back the same.
  EXPECT_NE(c.ToYaml().find(std::filesystem::absolute(c.meshes[0].file).string()), std::string::npos);
  SceneLighting l;
  const Scene s = generate_scene(c, 23.0, 7, l);
  ASSERT_EQ(s.objects.size(), 3u);
  for (std::size_t k = 1; k < 3; ++k) {
    const Primitive& p = s.objects[k];
    ASSERT_EQ(p.shape, Shape::Mesh);
    EXPECT_NEAR(p.mesh->size_mm()[2], 5.0, 1e-6);  // 10 units x 0.5 mm
    double z_min = 1e9;
    for (const auto& v : p.mesh->vertices()) z_min = std::min(z_min, (p.R * cv::Vec3d(v) + p.t)[2]);
    EXPECT_NEAR(z_min, 0.0, 1e-5);
    EXPECT_EQ(s.to_json()["objects"][k]["shape"], "mesh");
  }
  // Clear errors: a missing or unreadable file, an unknown key.
  std::ofstream(dir + "/bad.yaml") << "meshes:\n  - {file: parts/none.stl}\n";
  try {
    SceneConfig::Load(dir + "/bad.yaml");
    ADD_FAILURE() << "a missing mesh was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("none.stl"), std::string::npos) << e.what();
  }
  std::ofstream(dir + "/parts/junk.stl") << "this is not a mesh\n";
  EXPECT_THROW(TriangleMesh::Load(dir + "/parts/junk.stl", 1.0), Error);
  std::ofstream(dir + "/typo.yaml") << "meshes:\n  - {file: parts/tetra.obj, scael: 2}\n";
  EXPECT_THROW(SceneConfig::Load(dir + "/typo.yaml"), Error);
  std::filesystem::remove_all(dir);
}

TEST(Simulator, TheDocsTablesListExactlyTheKeysTheRigAndSceneFilesHold) {
  // The effective files as a run writes them, for the shipped rig and the
  // scene file with a mesh (a default scene lists no meshes).
  const auto rig = RigConfig::Load(HSURE_SOURCE_DIR "/configs/rigs/cpu-128.yaml");
  EXPECT_EQ(test::yaml_keys(rig.ToYaml()),
            test::documented_keys(HSURE_SOURCE_DIR "/docs/configs.md", {"Rig (", "Virtual rig"}));
  const auto scene = SceneConfig::Load(HSURE_SOURCE_DIR "/configs/scenes/your-part.yaml");
  EXPECT_EQ(test::yaml_keys(scene.ToYaml()), test::documented_keys(HSURE_SOURCE_DIR "/docs/configs.md", {"Scenes ("}));
  // Each reads back to the same file.
  const auto dir = std::filesystem::temp_directory_path() / ("hsure-docs-keys-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "rig.yaml") << rig.ToYaml();
  std::ofstream(dir / "scene.yaml") << scene.ToYaml();
  EXPECT_EQ(RigConfig::Load((dir / "rig.yaml").string()).ToYaml(), rig.ToYaml());
  EXPECT_EQ(SceneConfig::Load((dir / "scene.yaml").string()).ToYaml(), scene.ToYaml());
  std::filesystem::remove_all(dir);
}
