#include "data/merge.h"

#include <algorithm>
#include <memory>

#include "data/dataset.h"
#include "util/atomic_file.h"
#include "util/error.h"
#include "util/progress.h"

namespace hsure::data {

namespace {

// Everything but the shard's own place must agree between shards of one run.
void check_same_run(const DatasetInfo& a, const DatasetInfo& b, const std::string& path_a, const std::string& path_b) {
  auto same = [&](bool ok, const std::string& what) {
    check(ok, "'" + path_b + "' is not a shard of the same run as '" + path_a + "': its " + what +
                  " differs; merge only the shards of one `hsure-data simulate --shard I/N` run");
  };
  same(a.kind == b.kind && a.generator_version == b.generator_version, "kind or generator version");
  same(a.rig_yaml == b.rig_yaml && a.calibration_yaml == b.calibration_yaml, "rig or calibration");
  same(a.scene_config_yaml == b.scene_config_yaml && a.seed == b.seed, "scene configuration or seed");
  same(a.size == b.size && a.has_truth == b.has_truth && a.sequence_frames == b.sequence_frames,
       "image size, ground truth or sequence length");
  same(a.shard_count == b.shard_count && a.total_scenes == b.total_scenes, "shard count or total scene count");
}

}  // namespace

MergeSummary merge_shards(const std::vector<std::string>& paths, const std::string& out, bool progress) {
  check(!paths.empty(), "merge needs the shard files to join");
  std::vector<std::unique_ptr<DatasetReader>> shards;
  for (const auto& p : paths) {
    check_output_is_not_an_input(out, {p});
    shards.push_back(std::make_unique<DatasetReader>(p));
    const DatasetInfo& i = shards.back()->info();
    check(i.shard_count > 1, "'" + p + "' is a whole dataset, not a shard (it has no shard attribute)");
    if (shards.size() > 1) check_same_run(shards.front()->info(), i, paths.front(), p);
  }
  std::vector<int> order(shards.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = static_cast<int>(k);
  std::sort(order.begin(), order.end(),
            [&](int a, int b) { return shards[a]->info().shard_index < shards[b]->info().shard_index; });
  const DatasetInfo& first = shards[order.front()]->info();
  const int count = first.shard_count, total = first.total_scenes;
  for (int k = 0; k < count; ++k) {
    check(k < static_cast<int>(order.size()) && shards[order[k]]->info().shard_index == k,
          "shard " + std::to_string(k) + "/" + std::to_string(count) + " is missing or given twice (got " +
              std::to_string(paths.size()) + " files for " + std::to_string(count) + " shards)");
    const DatasetInfo& i = shards[order[k]]->info();
    const auto [begin, end] = shard_range(total, k, count);
    check(i.first_scene == begin && i.num_scenes == end - begin,
          "'" + paths[order[k]] + "' holds scenes [" + std::to_string(i.first_scene) + ", " +
              std::to_string(i.first_scene + i.num_scenes) + ") but shard " + std::to_string(k) + "/" +
              std::to_string(count) + " of " + std::to_string(total) + " scenes should hold [" + std::to_string(begin) +
              ", " + std::to_string(end) + ")");
  }
  check(static_cast<int>(order.size()) == count,
        "got " + std::to_string(paths.size()) + " files for " + std::to_string(count) + " shards");

  DatasetInfo info = first;
  info.num_scenes = total;
  info.shard_index = 0;
  info.shard_count = 1;
  info.first_scene = 0;
  DatasetWriter writer(out, info);
  Progress bar("merge", total, progress);
  for (int k = 0; k < count; ++k) {
    const DatasetReader& r = *shards[order[k]];
    for (int s = 0; s < r.size(); ++s) {
      const int global = r.info().first_scene + s;
      const GroundTruth truth = info.has_truth ? r.truth(s) : GroundTruth{};
      writer.write(global, r.labels(s), info.has_truth ? &truth : nullptr, r.seed(s), r.split()[s], r.scene_json(s));
      bar.step();
    }
  }
  bar.finish();
  writer.commit();
  return {count, total};
}

}  // namespace hsure::data
