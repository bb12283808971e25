#pragma once
// The keys a configuration writer emits against the keys its docs table
// lists, so that a key added to a reader and writer but not to the docs, or
// documented but missing from the writer (read back as its default on
// --resume), fails a test.
#include <yaml-cpp/yaml.h>

#include <fstream>
#include <set>
#include <string>

namespace hsure::test {

// Dotted paths of the leaves of a YAML document; a list of maps contributes
// its elements' keys under the list's name (meshes.file).
inline void collect_keys(const YAML::Node& n, const std::string& prefix, std::set<std::string>& out) {
  if (n.IsMap()) {
    for (const auto& kv : n)
      collect_keys(kv.second, prefix.empty() ? kv.first.as<std::string>() : prefix + "." + kv.first.as<std::string>(),
                   out);
  } else if (n.IsSequence() && n.size() > 0 && n[0].IsMap()) {
    for (const auto& e : n) collect_keys(e, prefix, out);
  } else {
    out.insert(prefix);
  }
}

inline std::set<std::string> yaml_keys(const std::string& yaml) {
  std::set<std::string> keys;
  collect_keys(YAML::Load(yaml), "", keys);
  return keys;
}

// The keys in the first column of the tables under the headings of `path`
// that start with one of `headings` (up to the next heading of any level,
// code blocks skipped):
// every backticked word, where a word without a dot after a dotted one
// shares its prefix (`radiometry.projector_defocus_px`, `camera_defocus_px`).
inline std::set<std::string> documented_keys(const std::string& path, const std::set<std::string>& headings) {
  std::ifstream in(path);
  std::set<std::string> keys;
  bool inside = false, code = false;
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("```", 0) == 0) code = !code;
    if (code) continue;
    if (line.rfind('#', 0) == 0) {
      const std::string title = line.substr(line.find(' ') + 1);
      inside = false;
      for (const auto& h : headings) inside = inside || title.rfind(h, 0) == 0;
      continue;
    }
    if (!inside || line.rfind("| `", 0) != 0) continue;
    const std::string cell = line.substr(1, line.find('|', 1) - 1);
    std::string prefix;
    for (std::size_t a = cell.find('`'); a != std::string::npos; a = cell.find('`', a + 1)) {
      const std::size_t b = cell.find('`', a + 1);
      if (b == std::string::npos) break;
      const std::string word = cell.substr(a + 1, b - a - 1);
      const std::size_t dot = word.rfind('.');
      if (dot != std::string::npos) prefix = word.substr(0, dot + 1);
      keys.insert(dot == std::string::npos ? prefix + word : word);
      a = b;
    }
  }
  return keys;
}

}  // namespace hsure::test
