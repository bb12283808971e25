// hsure-calib: camera-projector calibration from board captures.
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>
#include <opencv2/core.hpp>

#include <filesystem>
#include <thread>

#include "calib/calibrate.h"
#include "util/atomic_file.h"
#include "util/cli_options.h"
#include "util/error.h"
#include "util/main_guard.h"
#include "util/version.h"

int main(int argc, char** argv) {
  // The command line's definition and parsing too run inside guarded_main:
  // nothing a tool does can end it through std::terminate.
  return hsure::guarded_main([&] {
    CLI::App app{"HSURE calibration: camera and projector from captures of a board (docs/calibration.md)"};
    hsure::cli::add_version(app);
    std::string captures, board_path, rig_path, out;
    std::vector<std::string> rig_overrides, board_overrides;
    int threads = 0;
    hsure::calib::CalibOptions o;
    app.add_option("--captures", captures, "folder with one folder of captures per board pose")
        ->required()
        ->check(CLI::ExistingDirectory);
    app.add_option("--board", board_path, "board description (configs/boards/*.yaml)")
        ->required()
        ->check(CLI::ExistingFile);
    app.add_option("--rig", rig_path, "rig file: fringe set, projector and camera sizes")
        ->required()
        ->check(CLI::ExistingFile);
    app.add_option("--out", out, "calibration file to write (.yaml); beside it .opencv.yaml, .report.json, .residuals/")
        ->required();
    app.add_option("--min-poses", o.min_poses, "fewest usable poses accepted");
    app.add_option("--reference-pose", o.reference_pose, "pose folder whose board plane is the reference plane");
    app.add_option("--distortion", o.distortion, "lens distortion terms to estimate for both devices")
        ->check(CLI::IsMember(hsure::calib::distortion_models()));
    app.add_option("--window-px", o.window_px, "radius of the phase fit around each feature, camera px");
    hsure::cli::add_overrides(app, rig_overrides, "override a rig value (rig.key=value)");
    hsure::cli::add_overrides(app, board_overrides, "override a board value, e.g. --board-set spacing_mm=2",
                              "--board-set");
    hsure::cli::add_threads(app, threads);
    CLI11_PARSE(app, argc, argv);
    cv::setNumThreads(threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency())));
    hsure::check_output_is_not_an_input(out, {rig_path, board_path});
    const auto rig = hsure::data::RigConfig::Load(rig_path, rig_overrides, hsure::data::RigConfig::Use::kImport);
    const auto board = hsure::data::BoardConfig::Load(board_path, board_overrides);
    const auto r = hsure::calib::calibrate_from_captures(captures, board, rig, o);
    for (const auto& p : r.poses)
      if (!p.used) spdlog::warn("pose {} skipped: {}", p.name, p.skipped_because);
    const std::filesystem::path path(out);
    const std::string stem = (path.parent_path() / path.stem()).string();
    const nlohmann::json report = r.report();
    hsure::write_file_atomic(stem + ".report.json", report.dump(2) + "\n");
    hsure::write_file_atomic(stem + ".opencv.yaml", hsure::calib::to_opencv_stereo_yaml(r.calibration));
    hsure::calib::write_residual_images(r, captures, stem + ".residuals");
    hsure::fpp::save_calibration(r.calibration, out);
    spdlog::info(
        "{} of {} poses used; reprojection RMS camera {:.3f} px, projector {:.3f} px (each alone), "
        "{:.3f} px jointly; reference plane from {}; wrote {}",
        report["poses_used"].get<int>(), r.poses.size(), r.camera_rms_px, r.projector_rms_px, r.joint_rms_px,
        r.reference_pose, out);
    return 0;
  });
}
