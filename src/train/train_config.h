#pragma once
// TrainConfig from and to YAML (configs/paper.yaml, configs/cpu-demo.yaml;
// docs/training.md). Unknown keys are rejected; overrides are
// "section.key=value" as everywhere else.
#include <string>
#include <vector>

#include "train/trainer.h"

namespace hsure::train {

TrainConfig load_train_config(const std::string& path, const std::vector<std::string>& overrides = {});
TrainConfig parse_train_config(const std::string& yaml_text, const std::string& name,
                               const std::vector<std::string>& overrides = {});
std::string to_yaml(const TrainConfig& c);

}  // namespace hsure::train
