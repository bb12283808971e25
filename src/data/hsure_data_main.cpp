// hsure-data: projector patterns, simulated datasets, imported captures, inspection.
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>
#include <opencv2/core.hpp>

#include <cstdio>
#include <thread>

#include "data/board.h"
#include "data/import.h"
#include "data/inspect.h"
#include "data/merge.h"
#include "data/pattern_export.h"
#include "data/simulate.h"
#include "util/atomic_file.h"
#include "util/cli_options.h"
#include "util/error.h"
#include "util/main_guard.h"
#include "util/version.h"

int main(int argc, char** argv) {
  // The command line's definition and parsing too run inside guarded_main:
  // nothing a tool does can end it through std::terminate.
  return hsure::guarded_main([&] {
    CLI::App app{"HSURE data tool: patterns, simulation, capture import, inspection"};
    int threads = 0;
    hsure::cli::add_subcommand_tool_options(app, threads);

    std::string rig_path, scenes_path, out, manifest, dump_frames, dataset, shard;
    std::vector<std::string> shard_files;
    std::vector<std::string> rig_overrides, scene_overrides;
    int sequence = 0, poses = 12;
    std::uint64_t seed = 1;
    double max_tilt_deg = 30;
    bool quiet = false, as_json = false, calibration = false;

    auto* pattern = app.add_subcommand("pattern", "write the HFCF, PSP sequences, spectrum and design report of a rig");
    pattern->add_option("--rig", rig_path, "rig configuration (configs/rigs/*.yaml)")
        ->required()
        ->check(CLI::ExistingFile);
    pattern->add_option("--out", out, "output folder")->required();
    hsure::cli::add_overrides(*pattern, rig_overrides,
                              "override a rig value, e.g. --set fringes.carrier_periods_px=[4,6,9]");
    pattern->add_flag("--calibration", calibration,
                      "also write the calibration sequence (white, fringes along rows and columns) to OUT/calibration");

    std::string board_path;
    auto* board = app.add_subcommand("board", "capture a calibration board at random poses with the virtual rig");
    board->add_option("--rig", rig_path, "rig configuration")->required()->check(CLI::ExistingFile);
    board->add_option("--board", board_path, "board description (configs/boards/*.yaml)")
        ->required()
        ->check(CLI::ExistingFile);
    board->add_option("--poses", poses, "number of board poses")->check(CLI::PositiveNumber);
    board->add_option("--seed", seed, "seed of the poses and the noise");
    board->add_option("--max-tilt-deg", max_tilt_deg, "largest tilt of the board from the reference plane")
        ->check(CLI::Range(0.0, 60.0));
    board->add_option("--out", out, "captures folder (one folder per pose)")->required();
    std::string board_calib;
    board
        ->add_option("--calib", board_calib,
                     "capture with this calibration (its lens distortion included) instead of the rig's virtual "
                     "geometry")
        ->check(CLI::ExistingFile);
    hsure::cli::add_overrides(*board, rig_overrides, "override a rig value (rig.key=value)");

    auto* sim = app.add_subcommand("simulate", "render scenes with the virtual rig into an HDF5 dataset");
    sim->add_option("--rig", rig_path, "rig configuration")->required()->check(CLI::ExistingFile);
    sim->add_option("--scenes", scenes_path, "scene configuration (configs/scenes/*.yaml)")
        ->required()
        ->check(CLI::ExistingFile);
    sim->add_option("--out", out, "dataset file (.h5)")->required();
    sim->add_option("--sequence", sequence, "render one dynamic sequence of K frames instead")
        ->check(CLI::PositiveNumber);
    hsure::cli::add_overrides(*sim, rig_overrides, "override a rig value (rig.key=value)");
    hsure::cli::add_overrides(*sim, scene_overrides, "override a scene value, e.g. --scene-set count=20",
                              "--scene-set");
    std::string sim_calib;
    sim->add_option("--calib", sim_calib,
                    "render with this measured calibration (hsure-calib) instead of the rig's virtual geometry")
        ->check(CLI::ExistingFile);
    sim->add_option("--dump-frames", dump_frames, "also write the sensor frames and an import manifest here");
    sim->add_option("--shard", shard, "write only shard I of N (I/N, 0-based), to be joined by `merge`");
    hsure::cli::add_quiet(*sim, quiet);

    auto* merge = app.add_subcommand("merge", "join the shards of a `simulate --shard` run into one dataset");
    merge->add_option("shards", shard_files, "the N shard files, in any order")->required()->check(CLI::ExistingFile);
    merge->add_option("--out", out, "merged dataset file (.h5)")->required();
    hsure::cli::add_quiet(*merge, quiet);

    auto* imp = app.add_subcommand("import", "build a dataset from real captures listed in a manifest");
    imp->add_option("--manifest", manifest, "capture manifest (docs/dataset.md)")->required()->check(CLI::ExistingFile);
    imp->add_option("--out", out, "dataset file (.h5)")->required();
    hsure::cli::add_quiet(*imp, quiet);

    auto* ins = app.add_subcommand("inspect", "summarise a dataset and the quality of its labels");
    ins->add_option("dataset", dataset, "dataset file")->required();
    ins->add_flag("--json", as_json, "print the full report as JSON");

    CLI11_PARSE(app, argc, argv);
    cv::setNumThreads(threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));
    if (*pattern) {
      const auto rig = hsure::data::RigConfig::Load(rig_path, rig_overrides);
      const auto report = hsure::data::export_patterns(rig, out);
      spdlog::info("design ok: p_min {:.3g} projector px, finest camera period {:.3g} px", report.p_min_projector_px,
                   report.finest_period_camera_px);
      for (const auto& g : report.groups)
        spdlog::info("  {:>4}: carrier {:.4f} cyc/px, gap {:.1f} bins, crosstalk {:.1f} dB", g.name,
                     g.carrier_cycles_per_px, g.gap_to_other_groups_bins, g.crosstalk_db);
      spdlog::info("wrote {}/hfcf.png, psp/, spectrum.png, design.json", out);
      if (calibration) {
        hsure::data::export_calibration_patterns(rig.fringes, out + "/calibration");
        spdlog::info("wrote the calibration sequence to {}/calibration (white.png, rows/, cols/)", out);
      }
    } else if (*board) {
      hsure::check_output_is_not_an_input(out, {rig_path, board_path, board_calib});
      const auto rig = hsure::data::RigConfig::Load(rig_path, rig_overrides);
      const auto b = hsure::data::BoardConfig::Load(board_path);
      hsure::data::simulate_board_captures(rig, b, poses, seed, max_tilt_deg, out, board_calib);
      spdlog::info("wrote {} board poses to {} (truth.yaml: the calibration they were captured with)", poses, out);
    } else if (*sim) {
      hsure::check_output_is_not_an_input(out, {rig_path, scenes_path, sim_calib});
      const auto rig = hsure::data::RigConfig::Load(rig_path, rig_overrides);
      const auto scenes = hsure::data::SceneConfig::Load(scenes_path, scene_overrides);
      hsure::fpp::require_valid_design(hsure::fpp::analyse_design(rig.fringes, rig.sampling));
      hsure::data::SimulateOptions o;
      o.out = out;
      o.sequence = sequence;
      o.dump_frames = dump_frames;
      o.calibration = sim_calib;
      o.progress = !quiet;
      if (!shard.empty()) {
        char rest = 0;
        hsure::check(std::sscanf(shard.c_str(), "%d/%d%c", &o.shard_index, &o.shard_count, &rest) == 2,
                     "--shard '" + shard + "' is not of the form I/N (e.g. --shard 0/4)");
      }
      const auto s = hsure::data::simulate(rig, scenes, o);
      spdlog::info("{} scenes in {:.1f} s ({:.1f} scenes/min), composite mask {:.1f}% of pixels; wrote {}", s.scenes,
                   s.seconds, s.scenes_per_minute, 100.0 * s.mask_fraction, out);
    } else if (*merge) {
      const auto s = hsure::data::merge_shards(shard_files, out, !quiet);
      spdlog::info("merged {} shards ({} scenes) into {}", s.shards, s.scenes, out);
    } else if (*imp) {
      const auto s = hsure::data::import_captures(manifest, out, !quiet);
      spdlog::info("imported {} scenes into {}", s.scenes, out);
    } else if (*ins) {
      const auto report = hsure::data::inspect_dataset(dataset);
      std::printf("%s", as_json ? (report.dump(2) + "\n").c_str() : hsure::data::format_inspection(report).c_str());
    }
    return 0;
  });
}
