#include "data/simulate.h"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "data/dataset.h"
#include "data/labels.h"
#include "data/manifest.h"
#include "data/render.h"
#include "fpp/image_io.h"
#include "util/atomic_file.h"
#include "util/error.h"
#include "util/progress.h"

namespace hsure::data {

namespace {

// Writes the sensor frames of one scene and returns its manifest entry.
CaptureScene dump_scene(const std::string& dir, const std::string& name, const SensorFrames& f,
                        const fpp::FringeSet& fringes) {
  CaptureScene entry;
  entry.name = name;
  fpp::write_png8(dir + "/" + name + "/hfcf.png", f.hfcf);
  entry.hfcf = name + "/hfcf.png";
  for (std::size_t i = 0; i < f.psp.size(); ++i) {
    PspFrames frames;
    frames.frequency = fpp::FringeSet::frequency_name(i, fringes.num_frequencies());
    for (std::size_t m = 0; m < f.psp[i].size(); ++m) {
      char file[64];
      std::snprintf(file, sizeof file, "%s/%s_%02zu.png", name.c_str(), frames.frequency.c_str(), m);
      fpp::write_png8(dir + "/" + file, f.psp[i][m]);
      frames.frames.push_back(file);
    }
    entry.psp.push_back(frames);
  }
  return entry;
}

}  // namespace

SimulateSummary simulate(const RigConfig& rig, const SceneConfig& sc, const SimulateOptions& o) {
  rig.Check();
  sc.Check();
  check(!o.out.empty(), "simulate needs an output path");
  const fpp::Calibration calib = rendering_calibration(rig, o.calibration);
  // The camera's field on the reference plane.
  const double field_mm = o.calibration.empty()
                              ? rig.sampling.camera_width * rig.sampling.camera_pitch_mm
                              : calib.camera.size.width * calib.camera.centre()[2] / calib.camera.K(0, 0);
  const ProjectorImages projector = make_projector_images(rig);
  const int n = o.sequence > 0 ? o.sequence : sc.count;
  const auto [begin, end] = shard_range(n, o.shard_index, o.shard_count);

  DatasetInfo info;
  info.kind = "simulated";
  info.num_scenes = end - begin;
  info.shard_index = o.shard_index;
  info.shard_count = o.shard_count;
  info.first_scene = begin;
  info.total_scenes = n;
  info.size = calib.camera.size;
  info.fringes = rig.fringes;
  info.rig_yaml = o.rig_yaml.empty() ? rig.ToYaml() : o.rig_yaml;
  info.scene_config_yaml = o.scene_yaml.empty() ? sc.ToYaml() : o.scene_yaml;
  info.calibration_yaml = fpp::calibration_to_yaml(calib);
  info.labels.amplitude_threshold = sc.amplitude_threshold;
  info.labels.min_height_mm = sc.min_valid_height_mm;
  info.labels.max_height_mm = sc.max_valid_height_mm;
  info.sequence_frames = o.sequence;
  info.seed = sc.seed;
  info.has_truth = true;
  const std::vector<std::uint8_t> split = o.sequence > 0 ? std::vector<std::uint8_t>(n, kTest) : make_split(n, sc.seed);

  std::vector<Scene> sequence;
  SceneLighting sequence_lighting;
  if (o.sequence > 0) sequence = generate_sequence(sc, field_mm, scene_seed(sc.seed, 0), o.sequence, sequence_lighting);

  DatasetWriter writer(o.out, info);
  const Preprocess pre{cv::Rect(), calib.camera.size};
  CaptureManifest manifest;
  if (!o.dump_frames.empty()) {
    std::filesystem::create_directories(o.dump_frames);
    save_calibration(calib, o.dump_frames + "/calibration.yaml");
    write_file_atomic(o.dump_frames + "/rig.yaml", info.rig_yaml);
    manifest.calibration = "calibration.yaml";
    manifest.rig = "rig.yaml";
    manifest.crop = "none";
    manifest.output = {calib.camera.size.width, calib.camera.size.height};
    manifest.labels = info.labels;
    manifest.labels.full_scale = 255;  // the frames are written as 8-bit PNG
  }
  // The per-scene record beside the dataset, written once the dataset is.
  std::string log;
  Progress progress("simulate", end - begin, o.progress);
  const auto t0 = std::chrono::steady_clock::now();
  double mask_sum = 0;
  for (int i = begin; i < end; ++i) {
    const auto ts = std::chrono::steady_clock::now();
    SceneLighting lighting;
    Scene scene;
    if (o.sequence > 0) {
      scene = sequence[i];
      lighting = sequence_lighting;
    } else {
      scene = generate_scene(sc, field_mm, scene_seed(sc.seed, i), lighting);
    }
    const RenderOutput r = render_scene(scene, lighting, rig, calib, projector);
    SceneLabels labels = make_labels(r.frames.hfcf, r.frames.psp, pre, rig.fringes, calib, info.labels);
    // The composite mask of a simulated scene also requires the pixel to be
    // lit whole (docs/dataset.md, "The mask"): the truth is then finite
    // wherever the mask is set.
    labels.mask &= r.fully_lit & (r.truth.shadow == 0);
    nlohmann::json js = scene.to_json();
    js["lighting"] = {{"ambient_scale", lighting.ambient_scale}, {"exposure_scale", lighting.exposure_scale}};
    writer.write(i - begin, labels, &r.truth, scene.seed, split[i], js.dump());
    if (!o.dump_frames.empty()) {
      char name[32];
      std::snprintf(name, sizeof name, "scene_%05d", i);
      manifest.scenes.push_back(dump_scene(o.dump_frames, name, r.frames, rig.fringes));
    }
    const double mask_fraction = cv::countNonZero(labels.mask) / static_cast<double>(labels.mask.total());
    mask_sum += mask_fraction;
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - ts).count();
    log += nlohmann::json{{"scene", i},
                          {"seed", scene.seed},
                          {"split", split[i]},
                          {"objects", scene.num_labels() - 1},
                          {"mask_fraction", mask_fraction},
                          {"seconds", secs}}
               .dump() +
           "\n";
    progress.step();
  }
  progress.finish();
  writer.commit();
  write_file_atomic(o.out + ".jsonl", log);
  if (!o.dump_frames.empty()) write_file_atomic(o.dump_frames + "/manifest.yaml", manifest.ToYaml());
  SimulateSummary s;
  s.scenes = end - begin;
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  s.scenes_per_minute = 60.0 * s.scenes / s.seconds;
  s.mask_fraction = mask_sum / s.scenes;
  return s;
}

}  // namespace hsure::data
