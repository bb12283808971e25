// hsure-infer: measurement with uncertainty (measure), the FTP baseline (ftp),
// and 3D from a user's phase map (reconstruct).
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>

#include <thread>

#include "infer/reconstruct.h"
#include "infer/run_measure.h"
#include "util/cli_options.h"
#include "util/error.h"
#include "util/main_guard.h"
#include "util/version.h"

int main(int argc, char** argv) {
  // The command line's definition and parsing too run inside guarded_main:
  // nothing a tool does can end it through std::terminate.
  return hsure::guarded_main([&] {
    CLI::App app{"HSURE inference: 3D measurement with pixel-wise uncertainty"};
    int threads = 0;
    hsure::cli::add_subcommand_tool_options(app, threads);

    hsure::infer::ReconstructOptions ro;
    std::string axis, mask;
    double periods = 0;
    auto* rec = app.add_subcommand("reconstruct", "point cloud, height and XYZ maps from an absolute phase map");
    rec->add_option("--phase", ro.phase, "absolute phase of the highest frequency: float32 TIFF or file.h5:/dataset")
        ->required();
    rec->add_option("--calib", ro.calib, "calibration YAML (ours or OpenCV stereo keys)")->required();
    rec->add_option("--out", ro.out, "output folder")->required();
    rec->add_option("--axis", axis, "projector axis the phase encodes (overrides the calibration)")
        ->check(CLI::IsMember({"rows", "cols"}));
    rec->add_option("--periods", periods, "fringe count of the highest frequency (overrides the calibration)")
        ->check(CLI::PositiveNumber);
    rec->add_option("--mask", mask, "8-bit mask image, nonzero = valid");

    hsure::infer::MeasureRequest mq;
    std::string snapshots = "all", precision = "fp32", device = "auto", ensemble_weights = "equal";
    bool no_recal = false;
    auto* mea = app.add_subcommand("measure", "run the three frequency networks on a dataset split");
    mea->add_option("--run", mq.runs, "run directory per frequency, high then mid then low")
        ->required()
        ->expected(1, 8);
    auto* data_opt = mea->add_option("--data", mq.data, "dataset (.h5)")->check(CLI::ExistingFile);
    auto* frames_opt =
        mea->add_option("--frames", mq.captures.frames, "captured HFCF frames (PNG/TIFF) or folders of them");
    data_opt->excludes(frames_opt);
    mea->add_option("--calib", mq.captures.calib, "calibration for --frames (camera at the network's resolution)");
    mea->add_option("--rig", mq.captures.rig, "rig configuration for --frames (the fringe set)");
    mea->add_option("--crop", mq.captures.crop, "ROI of --frames before INTER_AREA downsampling: centre or none");
    mea->add_option("--full-scale", mq.captures.full_scale, "saturation value of --frames (255 for 8-bit)");
    mea->add_option("--amplitude-threshold", mq.captures.amplitude_threshold, "mask threshold for --frames");
    hsure::cli::add_split(*mea, mq.split,
                          "auto, train, val, test or all (auto: all of an imported dataset, test of a simulated one)");
    mea->add_option("--out", mq.out, "prediction file (.h5)")->required();
    mea->add_option("--snapshots", snapshots,
                    "all (the ensemble), last (a single snapshot), N (the last N) or only:K (the K-th snapshot alone)");
    mea->add_option("--ensemble-weights", ensemble_weights,
                    "how the snapshots (or MC passes) are combined per pixel: equal (the article's mean) or "
                    "precision (each weighted by 1 / its own predicted variance)")
        ->check(CLI::IsMember({"equal", "precision"}));
    mea->add_option("--mc-dropout", mq.mc_passes, "MC dropout: T stochastic passes of the last snapshot");
    mea->add_option("--mc-seed", mq.mc_seed, "seed of MC dropout's masks (the same seed gives the same predictions)");
    hsure::cli::add_precision(*mea, precision);
    mea->add_option("--maps", mq.maps, "colour-mapped PNGs and a PLY for the first N frames");
    mea->add_option("--batch", mq.batch, "frames per network pass")->check(CLI::PositiveNumber);
    mea->add_option("--lanes", mq.lanes, "networks run side by side, the threads split between them (0: auto)")
        ->check(CLI::NonNegativeNumber);
    mea->add_flag("--tune-lanes", mq.tune_lanes,
                  "time the networks side by side and one after another in the setup and keep the faster "
                  "(two ensemble passes each way; without it, --lanes 0 runs them side by side)");
    hsure::cli::add_device(*mea, device);
    mea->add_option("--name", mq.name, "method name stored with the predictions");
    mea->add_flag("--no-recalibration", no_recal, "ignore a run's recalibration.json");
    mea->add_flag("--eager", mq.eager, "run the training networks instead of the BatchNorm-folded inference copies");
    mea->add_flag("--stream", mq.stream, "decode, infer and write in a pipeline; reports frames per second");

    std::string ftp_data, ftp_split = "auto", ftp_out;
    int ftp_maps = 0;
    auto* ftp = app.add_subcommand("ftp", "the FTP baseline on a dataset split's HFCF frames");
    ftp->add_option("--data", ftp_data, "dataset (.h5)")->required()->check(CLI::ExistingFile);
    hsure::cli::add_split(*ftp, ftp_split, "auto, train, val, test or all (as for measure)");
    ftp->add_option("--out", ftp_out, "prediction file (.h5)")->required();
    ftp->add_option("--maps", ftp_maps, "colour-mapped PNGs and a PLY for the first N frames");

    CLI11_PARSE(app, argc, argv);
    const int n_threads = threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    torch::set_num_threads(n_threads);
    cv::setNumThreads(n_threads);
    if (*rec) {
      if (!axis.empty()) ro.overrides.axis = hsure::fpp::parse_phase_axis(axis);
      if (periods > 0) ro.overrides.fringe_count = periods;
      if (!mask.empty()) ro.mask = mask;
      const auto s = hsure::infer::reconstruct(ro);
      spdlog::info("{} points ({} pixels skipped), height {:.4f} .. {:.4f} mm, mean {:.4f} mm; wrote {}/points.ply",
                   s.num_points, s.num_skipped, s.height_min_mm, s.height_max_mm, s.height_mean_mm, ro.out);
    } else if (*mea) {
      if (snapshots == "last")
        mq.snapshots = 1;
      else if (snapshots != "all") {
        const bool only = snapshots.rfind("only:", 0) == 0;
        try {
          std::size_t used = 0;
          const std::string number = only ? snapshots.substr(5) : snapshots;
          mq.snapshots = std::stoi(number, &used);
          hsure::check(used == number.size(), "");
        } catch (const std::exception&) {
          throw hsure::Error("--snapshots must be all, last, N or only:K, got '" + snapshots + "'");
        }
        hsure::check(mq.snapshots >= 1, "--snapshots N and only:K need a number >= 1");
        if (only) mq.snapshots = -mq.snapshots;
      }
      if (device == "cuda" || (device == "auto" && torch::cuda::is_available())) {
        hsure::check(torch::cuda::is_available(), "--device cuda: this LibTorch build sees no CUDA device");
        mq.device = torch::Device(torch::kCUDA);
      }
      mq.precision = hsure::model::resolve_precision(precision, mq.device.type());
      if (hsure::model::emulated_bf16(mq.precision, mq.device.type()))
        spdlog::warn(
            "this CPU has no native bf16 arithmetic: bf16 is emulated, slower than fp32 "
            "(--precision auto chooses fp32 here)");
      mq.recalibration = !no_recal;
      mq.ensemble_weights = hsure::fpp::parse_ensemble_weights(ensemble_weights);
      hsure::check(!mq.data.empty() || !mq.captures.frames.empty(), "measure needs --data or --frames");
      const auto t = hsure::infer::run_measure(mq);
      for (const auto& skipped : t.value("recalibration_skipped", nlohmann::json::array()))
        spdlog::warn("{}", skipped.get<std::string>());
      const double frames = t["frames"].get<double>();
      spdlog::info(
          "{} frames -> {}; per frame: load {:.1f} ms, network {:.1f} ms, uncertainty {:.1f} ms, "
          "unwrapping {:.1f} ms, triangulation {:.1f} ms, write {:.1f} ms",
          t["frames"].get<int>(), mq.out, 1e3 * t["load"].get<double>() / frames,
          1e3 * t["network"].get<double>() / frames, 1e3 * t["uncertainty"].get<double>() / frames,
          1e3 * t["unwrapping"].get<double>() / frames, 1e3 * t["triangulation"].get<double>() / frames,
          1e3 * t["write"].get<double>() / frames);
      spdlog::info(
          "loading the runs {:.0f} ms; network setup (folding, oneDNN primitives and weights for the input size) "
          "{:.0f} ms; first frame after {:.0f} ms; networks {}",
          1e3 * t["load_runs"].get<double>(), 1e3 * t["setup"].get<double>(), 1e3 * t.value("first_frame_latency", 0.0),
          t["lanes"].get<int>() > 1 ? std::to_string(t["lanes"].get<int>()) + " side by side"
                                    : std::string("one after another"));
      spdlog::info("{:.2f} frames per second{}", t["frames_per_second"].get<double>(),
                   t["streaming"].get<bool>() ? " (streaming: decode, networks and writing overlap)" : "");
    } else if (*ftp) {
      const auto t = hsure::infer::run_ftp(ftp_data, ftp_split, ftp_out, ftp_maps);
      const double frames = t["frames"].get<double>();
      spdlog::info("FTP: {} frames -> {}; per frame: ftp {:.1f} ms, unwrapping {:.1f} ms, triangulation {:.1f} ms",
                   t["frames"].get<int>(), ftp_out, 1e3 * t["ftp"].get<double>() / frames,
                   1e3 * t["unwrapping"].get<double>() / frames, 1e3 * t["triangulation"].get<double>() / frames);
    }
    return 0;
  });
}
