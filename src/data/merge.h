#pragma once
// `hsure-data merge`: shards written by `simulate --shard I/N` joined into the
// dataset an unsharded run would have written, scene for scene and with the
// global split.
#include <string>
#include <vector>

namespace hsure::data {

struct MergeSummary {
  int shards = 0, scenes = 0;
};

// Shards may come in any order; all N of one run must be present. Throws,
// writing nothing, for a missing, repeated or foreign shard.
MergeSummary merge_shards(const std::vector<std::string>& shards, const std::string& out, bool progress = true);

}  // namespace hsure::data
