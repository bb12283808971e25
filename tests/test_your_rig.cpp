// docs/your-rig.md end to end, on simulated "captures": export the patterns,
// capture a board, calibrate, simulate a training set of the user's part on
// the calibrated rig, train, import captures of the part, measure, evaluate.
// The virtual rig stands in for the user's camera and projector; the
// calibration is recovered from its board captures, never read from it.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "run_command.h"
#include "scratch_dir.h"

namespace fs = std::filesystem;
using hsure::test::run_command;

namespace {

const std::string kSrc = HSURE_SOURCE_DIR;
const std::string kData = HSURE_DATA_EXE, kCalib = HSURE_CALIB_EXE, kTrain = HSURE_TRAIN_EXE, kInfer = HSURE_INFER_EXE,
                  kEval = HSURE_EVAL_EXE;
const fs::path kScratch = hsure::test::scratch_dir("hsure_your_rig");

void step(const std::string& command) {
  const auto r = run_command(command);
  ASSERT_EQ(r.code, 0) << command << "\n" << r.output;
}

}  // namespace

TEST(YourRig, FromBoardCapturesToAMeasuredPart) {
  const fs::path& dir = kScratch;
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string D = dir.string(), rig = kSrc + "/configs/rigs/wide-128.yaml",
                    board = kSrc + "/configs/boards/calib-256.yaml", part = kSrc + "/configs/scenes/your-part.yaml";
  // 1. The projector's calibration sequence.
  step(kData + " pattern --rig " + rig + " --calibration --out " + D + "/patterns");
  ASSERT_TRUE(fs::exists(D + "/patterns/calibration/cols/low_05.png"));
  // 2. Board captures (here: the virtual rig's), pose_00 flat on the table.
  step(kData + " board --rig " + rig + " --board " + board + " --poses 8 --out " + D + "/board-captures");
  // 3. Calibration.
  step(kCalib + " --captures " + D + "/board-captures --board " + board + " --rig " + rig + " --out " + D +
       "/calib.yaml");
  const auto report = nlohmann::json::parse(std::ifstream(D + "/calib.report.json"));
  EXPECT_EQ(report["poses_used"], 8);
  EXPECT_LT(report["joint_rms_px"].get<double>(), 0.3);
  // 4. A training set of the part on the calibrated rig.
  step(kData + " simulate --quiet --rig " + rig + " --calib " + D + "/calib.yaml --scenes " + part +
       " --scene-set count=20 --out " + D + "/train.h5");
  // 5. One network per frequency (tiny here; configs/cpu-accuracy.yaml as it is for real).
  std::string runs;
  for (const char* f : {"high", "mid", "low"}) {
    step(kTrain + " --config " + kSrc + "/configs/cpu-accuracy.yaml --data " + D + "/train.h5 --freq " + f + " --out " +
         D + "/runs/" + f +
         " --set model.width=4 --set model.depth=2 --set train.epochs=2 --set schedule.first_cycle_epochs=0 "
         "--set schedule.T_0=1 --set 'train.snapshots=[1, 2]' --quiet");
    runs += " --run " + D + "/runs/" + f;
  }
  // 6. Captures of the part (here: rendered by the true rig, with other
  // scenes), imported with the measured calibration.
  step(kData + " simulate --quiet --rig " + rig + " --scenes " + part +
       " --scene-set count=4 --scene-set seed=77 --out " + D + "/truth.h5 --dump-frames " + D + "/captures");
  fs::copy_file(D + "/calib.yaml", D + "/captures/calibration.yaml", fs::copy_options::overwrite_existing);
  step(kData + " import --quiet --manifest " + D + "/captures/manifest.yaml --out " + D + "/part.h5");
  // The heights of the imported captures, from phase shifting and the
  // measured calibration, against the true rig's rendered heights; beside
  // them the same frames labelled with the true calibration (truth.h5).
  const auto cmp = run_command(
      HSURE_PYTHON " -c \"import h5py, numpy as np; a = h5py.File('" + D + "/part.h5'); t = h5py.File('" + D +
      "/truth.h5'); h = t['truth/height_mm'][:]; m = (a['mask'][:] > 0) & (t['mask'][:] > 0) & np.isfinite(h); "
      "print(np.median(np.abs(a['height_psp_mm'][:][m] - h[m])), np.median(np.abs(t['height_psp_mm'][:][m] - "
      "h[m])))\"");
  ASSERT_EQ(cmp.code, 0) << cmp.output;
  double measured = 0, exact = 0;
  std::istringstream(cmp.output) >> measured >> exact;
  std::printf(
      "median |height error| over the part's captures: %.4f mm with the measured calibration, %.4f mm with "
      "the true one\n",
      measured, exact);
  // The recovered focal lengths are within about 1% on this small rig
  // (docs/calibration.md), which scales heights by about as much: the parts
  // stand up to 16 mm.
  EXPECT_LT(measured, 0.2);
  EXPECT_LT(exact, measured);
  // 7. Measurement and 8. evaluation.
  step(kInfer + " measure" + runs + " --data " + D + "/part.h5 --split all --out " + D + "/pred.h5");
  step(kEval + " --data " + D + "/part.h5 --pred ours=" + D + "/pred.h5 --out " + D + "/report");
  const auto eval = nlohmann::json::parse(std::ifstream(D + "/report/report.json"));
  EXPECT_EQ(eval["methods"][0]["frames"], 4);
  EXPECT_TRUE(eval["methods"][0]["height_mae_mm"].is_number());
  fs::remove_all(dir);
}
