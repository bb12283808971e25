#pragma once
// Typed configuration from YAML. Every reader records which keys it consumed,
// and finish() rejects the ones nobody asked for, so a misspelt key is an
// error instead of a silently ignored setting. Command-line overrides are
// "dotted.key=value" assignments applied to the YAML tree before it is read,
// so every value in a file can be overridden without a flag per value.
#include <yaml-cpp/yaml.h>

#include <deque>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "util/error.h"

namespace hsure {

class YamlMap {
 public:
  // `where` is the key path of this map inside its document ("" at the root);
  // `source` names the document (a file path) in every message.
  YamlMap(const YAML::Node& node, std::string where, std::string source = "");

  bool has(const std::string& key) const;

  // Reads key into value if present; leaves the default otherwise.
  template <class T>
  void get(const std::string& key, T& value) {
    if (has(key)) value = convert<T>(key);
  }
  template <class T>
  void require(const std::string& key, T& value) {
    check(has(key), located("missing key '" + qualified(key) + "': add it to the configuration"));
    value = convert<T>(key);
  }
  YamlMap child(const std::string& key);
  bool has_child(const std::string& key) const;

  // Throws for every key present in the node but never read.
  void finish() const;
  const std::string& where() const { return where_; }
  std::string qualified(const std::string& key) const;
  // message prefixed with the document's name, when it has one.
  std::string located(const std::string& message) const;

 private:
  template <class T>
  T convert(const std::string& key) {
    read_.insert(key);
    try {
      return node_[key].as<T>();
    } catch (const YAML::Exception&) {
      throw Error(located("key '" + qualified(key) + "' has the wrong type or shape (value: " + YAML::Dump(node_[key]) +
                          "): see docs/configs.md"));
    }
  }

  YAML::Node node_;
  std::string where_, source_;
  std::set<std::string> read_;
  // Every key a reader asked about, present or not: the keys this map knows.
  mutable std::set<std::string> known_;
};

// The maps of a document's sections for a field visitor that reads
// "section.key": each made on first use, in that order, and finished with
// the root, so that a key nobody asked for is refused wherever it is.
class YamlSections {
 public:
  explicit YamlSections(YamlMap& root) : root_(root) {}
  // The section's map ("": the root itself).
  YamlMap& operator[](const std::string& section);
  // finish() of every section used, then of the root.
  void finish() const;

 private:
  YamlMap& root_;
  std::deque<std::pair<std::string, YamlMap>> sections_;  // references stay valid as it grows
};

// Loads a YAML file (clear errors for a missing file or a syntax error).
YAML::Node load_yaml(const std::string& path);

// Applies "a.b.c=value" (value parsed as YAML, e.g. 3, true, [1, 2]) to root,
// creating intermediate maps as needed.
void apply_override(YAML::Node& root, const std::string& assignment);

YAML::Node load_yaml_with_overrides(const std::string& path, const std::vector<std::string>& overrides);

// What our writers emit: a sequence of scalars on one line ([64, 8, 1]),
// any other node as it is; and a document as newline-terminated text.
YAML::Node flow_style(YAML::Node node);
std::string yaml_text(const YAML::Node& document);

}  // namespace hsure
