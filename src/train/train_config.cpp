#include "train/train_config.h"

#include <yaml-cpp/yaml.h>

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
}  // namespace

TrainConfig load_train_config(const std::string& path, const std::vector<std::string>& overrides) {
  return from_node(load_yaml_with_overrides(path, overrides), path);
}

TrainConfig parse_train_config(const std::string& text, const std::string& name,
                               const std::vector<std::string>& overrides) {
  YAML::Node node;
  try {
    node = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw Error("cannot parse training config '" + name + "': " + e.what());
  }
  for (const auto& o : overrides) apply_override(node, o);
  return from_node(node, name);
}

std::string to_yaml(const TrainConfig& c) {
  YAML::Node n;
  for_each_field(c, [&](const char* section, const char* key, const auto& field) {
    n[section][key] = flow_style(YAML::Node(field));
  });
  return yaml_text(n);
}

}  // namespace hsure::train
