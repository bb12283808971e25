#pragma once
// TrainConfig from and to YAML (configs/paper.yaml, configs/cpu-demo.yaml;
// docs/training.md). Unknown keys are rejected; overrides are
// "section.key=value" as everywhere else. A file may hold a per_frequency
// section (per_frequency.high.train.epochs: 64, ...): the settings of one
// frequency's network over the file's, applied for `frequency` ("": none).
#include <string>
#include <vector>

#include "train/trainer.h"

namespace hsure::train {

TrainConfig load_train_config(const std::string& path, const std::vector<std::string>& overrides = {},
                              const std::string& frequency = "");
TrainConfig parse_train_config(const std::string& yaml_text, const std::string& name,
                               const std::vector<std::string>& overrides = {}, const std::string& frequency = "");
std::string to_yaml(const TrainConfig& c);

}  // namespace hsure::train
