#include "train/train_config.h"

#include <yaml-cpp/yaml.h>

#include <optional>
#include <regex>

#include "util/config.h"

namespace hsure::train {

namespace {

// Every key of a training configuration, once: f(section, key, field) for
// each, in the order of the file. The reader and the writer both walk it,
// so a key cannot be read but not written (and so fall back to its default
// on --resume) or written but not read; tests/test_train.cpp checks the docs
// table against the writer's keys.
template <class Config, class F>
void for_each_field(Config& c, F&& f) {
  f("model", "kind", c.kind);
  f("model", "width", c.width);
  f("model", "depth", c.depth);
  f("model", "dropout", c.dropout);
  f("model", "upsample", c.upsample);
  f("loss", "alpha", c.loss.alpha);
  f("loss", "beta_max", c.loss.beta_max);
  f("loss", "beta_warmup_epochs", c.loss.beta_warmup_epochs);
  f("loss", "logvar_min", c.loss.logvar_min);
  f("loss", "logvar_max", c.loss.logvar_max);
  f("loss", "logvar_init", c.loss.logvar_init);
  f("loss", "nll", c.loss.nll);
  f("loss", "beta_nll_exponent", c.loss.beta_nll_exponent);
  f("loss", "nll_residual", c.loss.nll_residual);
  f("optim", "lr", c.lr);
  f("optim", "weight_decay", c.weight_decay);
  f("optim", "grad_clip_norm", c.grad_clip_norm);
  f("optim", "logvar_lr_multiplier", c.logvar_lr_multiplier);
  f("schedule", "T_0", c.T_0);
  f("schedule", "T_mult", c.T_mult);
  f("schedule", "eta_min", c.eta_min);
  f("schedule", "first_cycle_epochs", c.first_cycle_epochs);
  f("schedule", "restart_lr_scale", c.restart_lr_scale);
  f("train", "epochs", c.epochs);
  f("train", "batch_size", c.batch_size);
  f("train", "accumulation", c.accumulation);
  f("train", "early_stopping_patience", c.early_stopping_patience);
  f("train", "snapshots", c.snapshots);
  f("train", "seed", c.seed);
  f("train", "flip_along_fringes", c.flip_along_fringes);
  f("precision", "cpu", c.precision_cpu);
  f("precision", "cuda", c.precision_cuda);
  f("precision", "channels_last", c.channels_last);
  f("data", "input_size", c.input_size);
  f("data", "cache_mb", c.cache_mb);
}

TrainConfig from_node(YAML::Node node, const std::string& name) {
  YamlMap root(node, "", name);
  TrainConfig c;
  YamlSections sections(root);
  for_each_field(c, [&](const char* section, const char* key, auto& field) { sections[section].get(key, field); });
  sections.finish();
  try {
    c.Check();
  } catch (const std::exception& e) {
    throw Error("training config '" + name + "': " + e.what());
  }
  return c;
}

// Copies every key of `settings` over `node`, descending into the maps both
// hold, so that a frequency's section changes only the keys it names.
void merge_over(YAML::Node node, const YAML::Node& settings, const std::string& where) {
  check(settings.IsMap(), where + " must be a mapping of sections to settings (see docs/training.md)");
  for (const auto& kv : settings) {
    const std::string key = kv.first.as<std::string>();
    YAML::Node target = node[key];
    if (kv.second.IsMap() && target.IsDefined() && target.IsMap()) {
      merge_over(target, kv.second, where + "." + key);
    } else {
      node[key] = YAML::Clone(kv.second);
    }
  }
}

// The configuration of `frequency`'s network: the file's settings, then its
// `per_frequency.<frequency>` section over them, then the command line's
// --set over both (an explicit --set wins; --set per_frequency.* edits the
// section itself). Every frequency's section is read and checked, not only
// the one in use, so a misspelt key under another frequency is refused too.
TrainConfig resolve(YAML::Node node, const std::string& name, const std::vector<std::string>& overrides,
                    const std::string& frequency) {
  std::vector<std::string> later;
  for (const auto& o : overrides) {
    if (o.rfind("per_frequency.", 0) == 0) {
      apply_override(node, o);
    } else {
      later.push_back(o);
    }
  }
  YAML::Node per_frequency;
  if (node.IsMap() && node["per_frequency"]) {
    per_frequency = YAML::Clone(node["per_frequency"]);
    node.remove("per_frequency");
    check(per_frequency.IsMap(), "training config '" + name +
                                     "': per_frequency must map frequency names (high, mid, low) to settings (see "
                                     "docs/training.md)");
  }
  static const std::regex kFrequencyName("high|mid|low|f[1-9][0-9]*");
  std::optional<TrainConfig> chosen;
  for (const auto& kv : per_frequency) {
    const std::string f = kv.first.as<std::string>();
    const std::string where = "training config '" + name + "': per_frequency." + f;
    check(std::regex_match(f, kFrequencyName),
          where + " names no frequency: the names are high, mid and low (f1..fN for more than three)");
    YAML::Node merged = YAML::Clone(node);
    merge_over(merged, kv.second, where);
    if (f == frequency) {
      for (const auto& o : later) apply_override(merged, o);
      chosen = from_node(merged, name + " (per_frequency." + f + ")");
    } else {
      from_node(merged, name + " (per_frequency." + f + ")");
    }
  }
  if (chosen) return *chosen;
  for (const auto& o : later) apply_override(node, o);
  return from_node(node, name);
}
}  // namespace

TrainConfig load_train_config(const std::string& path, const std::vector<std::string>& overrides,
                              const std::string& frequency) {
  return resolve(load_yaml(path), path, overrides, frequency);
}

TrainConfig parse_train_config(const std::string& text, const std::string& name,
                               const std::vector<std::string>& overrides, const std::string& frequency) {
  YAML::Node node;
  try {
    node = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw Error("cannot parse training config '" + name + "': " + e.what());
  }
  return resolve(node, name, overrides, frequency);
}

std::string to_yaml(const TrainConfig& c) {
  YAML::Node n;
  for_each_field(c, [&](const char* section, const char* key, const auto& field) {
    n[section][key] = flow_style(YAML::Node(field));
  });
  return yaml_text(n);
}

}  // namespace hsure::train
