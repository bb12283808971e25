#include "util/config.h"

#include <filesystem>
#include <sstream>

namespace hsure {

YamlMap::YamlMap(const YAML::Node& node, std::string where, std::string source)
    : node_(node), where_(std::move(where)), source_(std::move(source)) {
  check(node_.IsMap() || node_.IsNull(), located("'" + (where_.empty() ? std::string("the document") : where_) +
                                                 "' must be a mapping of keys to values"));
}

std::string YamlMap::located(const std::string& message) const {
  return source_.empty() ? message : source_ + ": " + message;
}

bool YamlMap::has(const std::string& key) const {
  known_.insert(key);
  return node_.IsMap() && node_[key].IsDefined() && !node_[key].IsNull();
}

bool YamlMap::has_child(const std::string& key) const { return has(key) && node_[key].IsMap(); }

std::string YamlMap::qualified(const std::string& key) const { return where_.empty() ? key : where_ + "." + key; }

YamlMap YamlMap::child(const std::string& key) {
  read_.insert(key);
  if (!has(key)) return YamlMap(YAML::Node(YAML::NodeType::Null), qualified(key), source_);
  check(node_[key].IsMap(), located("key '" + qualified(key) + "' must be a mapping"));
  return YamlMap(node_[key], qualified(key), source_);
}

YamlMap& YamlSections::operator[](const std::string& section) {
  if (section.empty()) return root_;
  for (auto& [name, map] : sections_)
    if (name == section) return map;
  return sections_.emplace_back(section, root_.child(section)).second;
}

void YamlSections::finish() const {
  for (const auto& s : sections_) s.second.finish();
  root_.finish();
}

void YamlMap::finish() const {
  if (!node_.IsMap()) return;
  std::vector<std::string> unknown;
  for (const auto& kv : node_) {
    // YAML allows a list or a mapping as a key ("? [a, b]: 1"); ours are names.
    check(kv.first.IsScalar(),
          located("a key " + (where_.empty() ? std::string("at the top level") : "under '" + where_ + "'") +
                  " is a list or a mapping, not a name (see docs/configs.md)"));
    const std::string key = kv.first.as<std::string>();
    if (!read_.count(key)) unknown.push_back(qualified(key));
  }
  if (unknown.empty()) return;
  std::ostringstream msg;
  msg << "unknown configuration key" << (unknown.size() > 1 ? "s" : "") << ":";
  for (const auto& k : unknown) msg << " '" << k << "'";
  msg << "; valid keys " << (where_.empty() ? std::string("at the top level") : "under '" + where_ + "'") << ":";
  for (const auto& k : known_) msg << " " << k;
  msg << " (see docs/configs.md)";
  throw Error(located(msg.str()));
}

YAML::Node load_yaml(const std::string& path) {
  check(std::filesystem::is_regular_file(path), "configuration file '" + path + "' does not exist: check the path");
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw Error("cannot parse YAML '" + path + "': " + e.what());
  }
  // An empty document would silently mean "every default" (e.g. 100 default
  // scenes for an empty scenes file): almost always a wrong or unsaved file.
  check(!root.IsNull(), "configuration file '" + path +
                            "' is empty: write at least one key (the defaults are listed in docs/configs.md)");
  return root;
}

void apply_override(YAML::Node& root, const std::string& assignment) {
  const auto eq = assignment.find('=');
  check(eq != std::string::npos && eq > 0, "override '" + assignment + "' must look like key.subkey=value");
  const std::string key = assignment.substr(0, eq);
  YAML::Node value;
  try {
    value = YAML::Load(assignment.substr(eq + 1));
  } catch (const YAML::Exception& e) {
    throw Error("override '" + assignment + "': value is not valid YAML: " + e.what());
  }
  std::vector<std::string> parts;
  std::stringstream ss(key);
  for (std::string part; std::getline(ss, part, '.');) {
    check(!part.empty(), "override '" + assignment + "' has an empty key component");
    parts.push_back(part);
  }
  // yaml-cpp nodes are handles: walking with operator[] on copies would
  // rebind them, so descend with reset() on a fresh handle at each level.
  YAML::Node node;
  node.reset(root);
  for (std::size_t i = 0; i + 1 < parts.size(); ++i) {
    YAML::Node next = node[parts[i]];
    check(!next.IsDefined() || next.IsNull() || next.IsMap(),
          "override '" + assignment + "': '" + parts[i] + "' is not a mapping");
    if (!next.IsDefined() || next.IsNull()) {
      node[parts[i]] = YAML::Node(YAML::NodeType::Map);
    }
    YAML::Node child = node[parts[i]];
    node.reset(child);
  }
  node[parts.back()] = value;
}

YAML::Node load_yaml_with_overrides(const std::string& path, const std::vector<std::string>& overrides) {
  YAML::Node root = load_yaml(path);
  for (const auto& o : overrides) apply_override(root, o);
  return root;
}

YAML::Node flow_style(YAML::Node node) {
  if (node.IsSequence()) node.SetStyle(YAML::EmitterStyle::Flow);
  return node;
}

std::string yaml_text(const YAML::Node& document) {
  YAML::Emitter e;
  e << document;
  return std::string(e.c_str()) + "\n";
}

}  // namespace hsure
