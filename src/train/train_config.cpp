#include "train/train_config.h"

#include <yaml-cpp/yaml.h>

#include "util/config.h"

namespace hsure::train {

namespace {
TrainConfig from_node(YAML::Node node, const std::string& name) {
  YamlMap root(node, "", name);
  TrainConfig c;
  {
    YamlMap m = root.child("model");
    m.get("kind", c.kind);
    m.get("width", c.width);
    m.get("depth", c.depth);
    m.get("dropout", c.dropout);
    m.get("upsample", c.upsample);
    m.finish();
  }
  {
    YamlMap m = root.child("loss");
    m.get("alpha", c.loss.alpha);
    m.get("beta_max", c.loss.beta_max);
    m.get("beta_warmup_epochs", c.loss.beta_warmup_epochs);
    m.get("logvar_min", c.loss.logvar_min);
    m.get("logvar_max", c.loss.logvar_max);
    m.get("logvar_init", c.loss.logvar_init);
    m.get("nll", c.loss.nll);
    m.get("beta_nll_exponent", c.loss.beta_nll_exponent);
    m.finish();
  }
  {
    YamlMap m = root.child("optim");
    m.get("lr", c.lr);
    m.get("weight_decay", c.weight_decay);
    m.get("grad_clip_norm", c.grad_clip_norm);
    m.get("logvar_lr_multiplier", c.logvar_lr_multiplier);
    m.finish();
  }
  {
    YamlMap m = root.child("schedule");
    m.get("T_0", c.T_0);
    m.get("T_mult", c.T_mult);
    m.get("eta_min", c.eta_min);
    m.get("first_cycle_epochs", c.first_cycle_epochs);
    m.finish();
  }
  {
    YamlMap m = root.child("train");
    m.get("epochs", c.epochs);
    m.get("batch_size", c.batch_size);
    m.get("accumulation", c.accumulation);
    m.get("early_stopping_patience", c.early_stopping_patience);
    m.get("snapshots", c.snapshots);
    m.get("seed", c.seed);
    m.get("flip_along_fringes", c.flip_along_fringes);
    m.finish();
  }
  {
    YamlMap m = root.child("precision");
    m.get("cpu", c.precision_cpu);
    m.get("cuda", c.precision_cuda);
    m.get("channels_last", c.channels_last);
    m.finish();
  }
  {
    YamlMap m = root.child("data");
    m.get("input_size", c.input_size);
    m.finish();
  }
  root.finish();
  try {
    c.Check();
  } catch (const Error& e) {
    throw Error("training config '" + name + "': " + e.what());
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
  auto flow = [](const std::vector<int>& v) {
    YAML::Node s(v);
    s.SetStyle(YAML::EmitterStyle::Flow);
    return s;
  };
  n["model"]["kind"] = c.kind;
  n["model"]["width"] = c.width;
  n["model"]["depth"] = c.depth;
  n["model"]["dropout"] = c.dropout;
  n["model"]["upsample"] = c.upsample;
  n["loss"]["alpha"] = c.loss.alpha;
  n["loss"]["beta_max"] = c.loss.beta_max;
  n["loss"]["beta_warmup_epochs"] = c.loss.beta_warmup_epochs;
  n["loss"]["logvar_min"] = c.loss.logvar_min;
  n["loss"]["logvar_max"] = c.loss.logvar_max;
  n["loss"]["logvar_init"] = c.loss.logvar_init;
  n["loss"]["nll"] = c.loss.nll;
  n["loss"]["beta_nll_exponent"] = c.loss.beta_nll_exponent;
  n["optim"]["lr"] = c.lr;
  n["optim"]["weight_decay"] = c.weight_decay;
  n["optim"]["grad_clip_norm"] = c.grad_clip_norm;
  n["optim"]["logvar_lr_multiplier"] = c.logvar_lr_multiplier;
  n["schedule"]["T_0"] = c.T_0;
  n["schedule"]["T_mult"] = c.T_mult;
  n["schedule"]["eta_min"] = c.eta_min;
  n["schedule"]["first_cycle_epochs"] = c.first_cycle_epochs;
  n["train"]["epochs"] = c.epochs;
  n["train"]["batch_size"] = c.batch_size;
  n["train"]["accumulation"] = c.accumulation;
  n["train"]["early_stopping_patience"] = c.early_stopping_patience;
  n["train"]["snapshots"] = flow(c.snapshots);
  n["train"]["seed"] = c.seed;
  n["train"]["flip_along_fringes"] = c.flip_along_fringes;
  n["precision"]["cpu"] = c.precision_cpu;
  n["precision"]["cuda"] = c.precision_cuda;
  n["precision"]["channels_last"] = c.channels_last;
  n["data"]["input_size"] = flow(c.input_size);
  YAML::Emitter e;
  e << n;
  return std::string(e.c_str()) + "\n";
}

}  // namespace hsure::train
