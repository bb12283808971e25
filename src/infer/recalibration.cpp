#include "infer/recalibration.h"

#include <filesystem>
#include <fstream>

#include "model/run_directory.h"
#include "util/error.h"

namespace hsure::infer {

nlohmann::json variance_map_json(const fpp::VarianceMap& map) { return {{"s2_phi", map.s2_phi}, {"scale", map.scale}}; }

fpp::VarianceMap read_variance_map(const std::string& dir) {
  const std::filesystem::path path = model::RunDirectory(dir).recalibration_json();
  if (!std::filesystem::is_regular_file(path)) return {};
  const std::string advice = ": refit it with hsure-eval --fit-recalibration, or measure with --no-recalibration";
  fpp::VarianceMap map;
  try {
    const nlohmann::json j = nlohmann::json::parse(std::ifstream(path));
    check(j.is_object() && j.contains("variance_map"),
          "'" + path.string() + "' has no variance_map (written by an earlier version, or not ours)" + advice);
    map.s2_phi = j["variance_map"].at("s2_phi").get<std::vector<double>>();
    map.scale = j["variance_map"].at("scale").get<std::vector<double>>();
  } catch (const nlohmann::json::exception& e) {
    throw Error("'" + path.string() + "' is not a recalibration of ours (" + e.what() + ")" + advice);
  }
  try {
    map.Check();
  } catch (const Error& e) {
    throw Error("'" + path.string() + "': " + e.what() + advice);
  }
  return map;
}

}  // namespace hsure::infer
