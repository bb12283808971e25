#pragma once
// The options every tool shares, each defined once: the same flag, help and
// check in hsure-data, hsure-train, hsure-infer and hsure-eval (and in the
// benchmarks and the GPU check). tests/docs_flags.py checks that every flag
// the documentation shows is one the tool's parser knows.
#include <CLI/CLI.hpp>

#include <string>
#include <vector>

#include "util/version.h"

namespace hsure::cli {

inline void add_version(CLI::App& app) { app.set_version_flag("--version", version_line()); }

// --threads N: 0 (the default) lets the tool choose, `default_text` says how.
inline CLI::Option* add_threads(CLI::App& app, int& threads, const std::string& default_text = "all cores") {
  return app.add_option("--threads", threads, "CPU threads (default: " + default_text + ")")
      ->check(CLI::NonNegativeNumber);
}

// The frame of a tool made of subcommands (hsure-data, hsure-infer): one is
// required, and the tool's own options (--version, --threads) may also follow
// the subcommand, as the docs write them.
inline void add_subcommand_tool_options(CLI::App& app, int& threads) {
  add_version(app);
  app.require_subcommand(1);
  app.fallthrough();
  add_threads(app, threads);
}

inline CLI::Option* add_device(CLI::App& app, std::string& device) {
  return app.add_option("--device", device, "auto, cpu or cuda")->check(CLI::IsMember({"auto", "cpu", "cuda"}));
}

inline CLI::Option* add_precision(CLI::App& app, std::string& precision) {
  return app.add_option("--precision", precision, "fp32, bf16, fp16 (CUDA) or auto")
      ->check(CLI::IsMember({"fp32", "bf16", "fp16", "auto"}));
}

// --split of a dataset; `help` says what auto means for the command.
inline CLI::Option* add_split(CLI::App& app, std::string& split, const std::string& help) {
  return app.add_option("--split", split, help)->check(CLI::IsMember({"auto", "train", "val", "test", "all"}));
}

// --set key=value (repeatable): overrides of a configuration file's values.
inline CLI::Option* add_overrides(CLI::App& app, std::vector<std::string>& overrides, const std::string& help,
                                  const std::string& flag = "--set") {
  return app.add_option(flag, overrides, help);
}

inline CLI::Option* add_quiet(CLI::App& app, bool& quiet) { return app.add_flag("--quiet", quiet, "no progress bar"); }

}  // namespace hsure::cli
