// hsure-eval: accuracy and uncertainty quality of predictions on a dataset.
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "eval/evaluate.h"
#include "util/cli_options.h"
#include "util/error.h"
#include "util/main_guard.h"
#include "util/version.h"

int main(int argc, char** argv) {
  // The command line's definition and parsing too run inside guarded_main:
  // nothing a tool does can end it through std::terminate.
  return hsure::guarded_main([&] {
    CLI::App app{"HSURE evaluation: accuracy and uncertainty calibration against a dataset"};
    hsure::cli::add_version(app);
    std::vector<std::string> preds, baselines;
    hsure::eval::EvalRequest q;
    std::string recal;
    int recal_bins = hsure::eval::kRecalibrationBins;
    app.add_option("--pred", preds, "[NAME=]prediction.h5 (repeat for the comparison table)")->required();
    app.add_option("--baseline", baselines, "[NAME=]prediction.h5 of a baseline (FTP, U-Net, ...), listed first");
    app.add_option("--data", q.data, "dataset the predictions were made on")->required()->check(CLI::ExistingFile);
    app.add_option("--out", q.out, "report folder (report.json, report.md)");
    app.add_option("--ence-bins", q.ence_bins, "equal-count sigma bins of ENCE")->check(CLI::PositiveNumber);
    app.add_option("--fit-recalibration", recal,
                   "NAME of a --pred (on the val split) whose phase-variance recalibration is written to its run "
                   "directories");
    app.add_option("--recalibration-bins", recal_bins,
                   "equal-count bins of the raw phase variance the recalibration's variance map is fitted over "
                   "(1: one scale)")
        ->check(CLI::PositiveNumber);
    CLI11_PARSE(app, argc, argv);
    for (const auto* list : {&baselines, &preds})
      for (const auto& p : *list) {
        // NAME=FILE, or FILE alone (named after its stem) when no '=' precedes an existing file.
        const auto eq = p.find('=');
        if (eq == std::string::npos || std::filesystem::exists(p))
          q.predictions.emplace_back(std::filesystem::path(p).stem().string(), p);
        else
          q.predictions.emplace_back(p.substr(0, eq), p.substr(eq + 1));
      }
    if (!recal.empty()) {
      std::string file;
      for (const auto& [name, f] : q.predictions)
        if (name == recal) file = f;
      hsure::check(!file.empty(), "--fit-recalibration: no --pred named '" + recal + "'");
      const auto j = hsure::eval::fit_recalibration(file, q.data, recal_bins);
      for (const auto& [freq, v] : j.items()) {
        const auto scale = v["variance_map"]["scale"].get<std::vector<double>>();
        spdlog::info("recalibration {}: variance x {:.4f} to x {:.4f} over {} knots", freq,
                     *std::min_element(scale.begin(), scale.end()), *std::max_element(scale.begin(), scale.end()),
                     scale.size());
      }
      return 0;
    }
    const auto report = hsure::eval::evaluate(q);
    std::printf("%s", hsure::eval::format_report(report).c_str());
    if (!q.out.empty()) spdlog::info("report: {}/report.md, {}/report.json", q.out, q.out);
    return 0;
  });
}
