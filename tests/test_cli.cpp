// End-to-end tests of the executables, run as a user would.
#include <gtest/gtest.h>

#include "run_command.h"

#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "data/dataset.h"
#include "data/h5_io.h"
#include "fpp/image_io.h"
#include "fpp/ply.h"
#include "scratch_dir.h"
#include "synthetic_rig.h"

using namespace hsure;
namespace fs = std::filesystem;

namespace {
using test::CommandResult;
CommandResult run(const std::string& args) { return test::run_command(args); }
// ctest runs tests as parallel processes: each gets its own folder.
const fs::path kScratch = test::scratch_dir("hsure_cli");
fs::path fresh_dir(const std::string& name) {
  const fs::path d = kScratch / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}
bool has_temporary_files(const fs::path& dir) {
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.path().filename().string().find(".tmp") != std::string::npos) return true;
  return false;
}
const std::string kData = HSURE_DATA_EXE, kInfer = HSURE_INFER_EXE;
const std::string kRig = HSURE_SOURCE_DIR "/configs/rigs/cpu-128.yaml";
}  // namespace

TEST(Cli, PatternWritesTheProjectorImagesAndReport) {
  const fs::path out = fresh_dir("pattern");
  const CommandResult r = run(kData + " pattern --rig " + kRig + " --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.output;
  const cv::Mat hfcf = fpp::read_image((out / "hfcf.png").string());
  EXPECT_EQ(hfcf.type(), CV_8U);
  EXPECT_EQ(hfcf.size(), cv::Size(160, 200));
  int frames = 0;
  for (const auto& e : fs::directory_iterator(out / "psp")) frames += e.path().extension() == ".png";
  EXPECT_EQ(frames, 9 + 6 + 6);
  EXPECT_TRUE(fs::exists(out / "spectrum.png"));
  const auto j = nlohmann::json::parse(std::ifstream(out / "design.json"));
  EXPECT_TRUE(j["ok"].get<bool>());
  EXPECT_EQ(j["groups"].size(), 3u);
  EXPECT_FALSE(has_temporary_files(out));
}

TEST(Cli, ConfigurationMistakesNameTheFileAndWhatIsValid) {
  const fs::path d = fresh_dir("config_errors");
  auto simulate = [&](const std::string& scenes_yaml) {
    const fs::path scenes = d / "scenes.yaml";
    std::ofstream(scenes) << scenes_yaml;
    return run(kData + " simulate --quiet --rig " + kRig + " --scenes " + scenes.string() + " --out " +
               (d / "ds.h5").string());
  };
  // An empty scenes file is refused instead of meaning 100 default scenes.
  CommandResult r = simulate("");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("is empty"), std::string::npos) << r.output;
  r = simulate("# only a comment\n");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("is empty"), std::string::npos) << r.output;
  // A wrongly typed value names the file and the key.
  r = simulate("count: many\n");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find((d / "scenes.yaml").string() + ": key 'count' has the wrong type"), std::string::npos)
      << r.output;
  // An unknown key lists the valid keys, also those the file leaves out.
  r = simulate("count: 2\nshape_weights: {sphere: 1, cube: 2}\n");
  EXPECT_NE(r.code, 0);
  for (const char* expected : {"'shape_weights.cube'", "box_steps", "cylinder", "freeform", "sphere"})
    EXPECT_NE(r.output.find(expected), std::string::npos) << expected << " in " << r.output;
  EXPECT_FALSE(fs::exists(d / "ds.h5"));
  // --version names the version and the commit.
  r = run(kData + " --version");
  EXPECT_EQ(r.code, 0);
  EXPECT_EQ(r.output.rfind("hsure ", 0), 0u) << r.output;
  EXPECT_NE(r.output.find("(commit "), std::string::npos) << r.output;
}

TEST(Cli, PatternRejectsAnAliasingDesignAndBadKeys) {
  const fs::path out = fresh_dir("aliased");
  const CommandResult r = run(kData + " pattern --rig " + kRig + " --out " + out.string() +
                              " --set 'fringes.carrier_periods_px=[1.25, 5, 10]'");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("lobe separation bound"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(out / "hfcf.png"));
  const auto j = nlohmann::json::parse(std::ifstream(out / "design.json"));
  EXPECT_FALSE(j["ok"].get<bool>());

  const CommandResult bad = run(kData + " pattern --rig " + kRig + " --out " + out.string() + " --set optics.mtf=3");
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("unknown configuration key: 'optics.mtf'"), std::string::npos) << bad.output;
}

class Reconstruct : public ::testing::Test {
 protected:
  void SetUp() override {
    dir = fresh_dir("reconstruct");
    calib = test::make_rig();
    fpp::save_calibration(calib, (dir / "calib.yaml").string());
    // A 2 mm step on a plane: heights 0 (left half) and 2 mm (right half).
    phase = cv::Mat(128, 128, CV_32F);
    truth = cv::Mat(128, 128, CV_32F);
    for (int v = 0; v < 128; ++v)
      for (int u = 0; u < 128; ++u) {
        const double h = u < 64 ? 0.0 : 2.0;
        const cv::Vec3d X = test::ray_plane(calib, u, v, 0, 0, h);
        phase.at<float>(v, u) = static_cast<float>(calib.absolute_phase(calib.projector.project(X).y));
        truth.at<float>(v, u) = static_cast<float>(h);
      }
  }
  fs::path dir;
  fpp::Calibration calib;
  cv::Mat phase, truth;
};

TEST_F(Reconstruct, TiffPhaseGivesPointsHeightsAndXyz) {
  phase.at<float>(0, 0) = NAN;
  fpp::write_tiff_f32((dir / "phase.tiff").string(), phase);
  const fs::path out = dir / "out";
  const CommandResult r = run(kInfer + " reconstruct --phase " + (dir / "phase.tiff").string() + " --calib " +
                              (dir / "calib.yaml").string() + " --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.output;
  const cv::Mat h = fpp::read_gray_float((out / "height_mm.tiff").string());
  ASSERT_EQ(h.size(), cv::Size(128, 128));
  EXPECT_TRUE(std::isnan(h.at<float>(0, 0)));
  double worst = 0;
  for (int i = 1; i < 128 * 128; ++i) worst = std::max(worst, double(std::abs(h.at<float>(i) - truth.at<float>(i))));
  EXPECT_LT(worst, 1e-3);
  const fpp::PlyCloud cloud = fpp::read_ply((out / "points.ply").string());
  EXPECT_EQ(cloud.vertices.size(), 128u * 128u - 1);
  EXPECT_EQ(cloud.properties, (std::vector<std::string>{"x", "y", "z", "height_mm", "phase"}));
  // numpy, an independent reader of the PLY layout and of the XYZ TIFF.
  EXPECT_EQ(std::system((HSURE_PYTHON " " HSURE_SOURCE_DIR "/tests/reference/ply_tiff_agree.py " + out.string() + " " +
                         std::to_string(128 * 128 - 1))
                            .c_str()),
            0);
  EXPECT_FALSE(has_temporary_files(out));
}

TEST_F(Reconstruct, Hdf5PhaseWithMaskAndPeriodsOverride) {
  // Phase of a 16-period fringe: the same geometry with --periods 16.
  cv::Mat half = phase * 0.5;
  data::write_h5_map((dir / "pred.h5").string(), "/absolute_phase/high", half);
  cv::Mat mask(128, 128, CV_8U, cv::Scalar(255));
  mask(cv::Rect(0, 0, 10, 128)).setTo(0);
  fpp::write_png8((dir / "mask.png").string(), mask);
  const fs::path out = dir / "out_h5";
  const CommandResult r = run(kInfer + " reconstruct --phase " + (dir / "pred.h5").string() +
                              ":/absolute_phase/high --calib " + (dir / "calib.yaml").string() + " --out " +
                              out.string() + " --periods 16 --axis rows --mask " + (dir / "mask.png").string());
  ASSERT_EQ(r.code, 0) << r.output;
  const auto s = nlohmann::json::parse(std::ifstream(out / "summary.json"));
  EXPECT_EQ(s["num_points"].get<int>(), 118 * 128);
  EXPECT_NEAR(s["height_mm"]["max"].get<double>(), 2.0, 1e-3);
  EXPECT_NEAR(s["height_mm"]["min"].get<double>(), 0.0, 1e-3);
}

TEST_F(Reconstruct, BadInputFailsWithAMessageAndWritesNothing) {
  fpp::write_tiff_f32((dir / "small.tiff").string(), cv::Mat::zeros(64, 64, CV_32F));
  CommandResult r = run(kInfer + " reconstruct --phase " + (dir / "small.tiff").string() + " --calib " +
                        (dir / "calib.yaml").string() + " --out " + (dir / "bad1").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("64x64 but the calibrated camera is 128x128"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir / "bad1" / "points.ply"));

  fpp::write_tiff_f32((dir / "nan.tiff").string(), cv::Mat(128, 128, CV_32F, cv::Scalar(NAN)));
  r = run(kInfer + " reconstruct --phase " + (dir / "nan.tiff").string() + " --calib " + (dir / "calib.yaml").string() +
          " --out " + (dir / "bad2").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("no valid pixel"), std::string::npos) << r.output;

  std::ofstream(dir / "broken.yaml") << "%YAML:1.0\ncamera: {K: [1, 2, 3]}\n";
  r = run(kInfer + " reconstruct --phase " + (dir / "nan.tiff").string() + " --calib " +
          (dir / "broken.yaml").string() + " --out " + (dir / "bad3").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("calibration"), std::string::npos) << r.output;

  r = run(kInfer + " reconstruct --phase " + (dir / "missing.h5").string() + ":/x --calib " +
          (dir / "calib.yaml").string() + " --out " + (dir / "bad4").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("does not exist"), std::string::npos) << r.output;
}

namespace {
const std::string kScenes = HSURE_SOURCE_DIR "/configs/scenes/demo.yaml";

}  // namespace

TEST(Cli, SimulateShardsMergeIntoTheUnshardedDatasetBitForBit) {
  const fs::path dir = fresh_dir("shards");
  const std::string sim = kData + " simulate --quiet --rig " + kRig + " --scenes " + kScenes + " --scene-set count=7";
  ASSERT_EQ(run(sim + " --out " + (dir / "whole.h5").string()).code, 0);
  for (int i = 0; i < 3; ++i) {
    const auto r =
        run(sim + " --shard " + std::to_string(i) + "/3 --out " + (dir / ("s" + std::to_string(i) + ".h5")).string());
    ASSERT_EQ(r.code, 0) << r.output;
  }
  {
    data::DatasetReader s1((dir / "s1.h5").string()), whole((dir / "whole.h5").string());
    EXPECT_EQ(s1.info().shard_index, 1);
    EXPECT_EQ(s1.info().first_scene, 2);
    EXPECT_EQ(s1.size(), 2);
    EXPECT_EQ(s1.info().total_scenes, 7);
    EXPECT_EQ(s1.seed(0), whole.seed(2));
    EXPECT_EQ(s1.split()[1], whole.split()[3]);
  }
  // The tool's --threads may follow the subcommand (the docs write it so).
  const auto inspected = run(kData + " inspect " + (dir / "s1.h5").string() + " --threads 1");
  EXPECT_EQ(inspected.code, 0) << inspected.output;
  EXPECT_NE(inspected.output.find("shard 1/3: global scenes 2..3 of 7"), std::string::npos) << inspected.output;
  // Shards given out of order still merge in scene order.
  const fs::path merged = dir / "merged.h5";
  auto r = run(kData + " merge --quiet " + (dir / "s2.h5").string() + " " + (dir / "s0.h5").string() + " " +
               (dir / "s1.h5").string() + " --out " + merged.string());
  ASSERT_EQ(r.code, 0) << r.output;
  // Every dataset and attribute compared by h5py, independently of our reader.
  r = run(HSURE_PYTHON " " HSURE_SOURCE_DIR "/tests/reference/h5_equal.py " + (dir / "whole.h5").string() + " " +
          merged.string());
  EXPECT_EQ(r.code, 0) << r.output;
  // Our writer records no times, so even the file bytes agree.
  EXPECT_EQ(run("cmp " + (dir / "whole.h5").string() + " " + merged.string()).code, 0);

  r = run(kData + " merge --quiet " + (dir / "s0.h5").string() + " " + (dir / "s2.h5").string() + " --out " +
          (dir / "bad.h5").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("shard 1/3 is missing"), std::string::npos) << r.output;
  r = run(kData + " merge --quiet " + (dir / "s0.h5").string() + " " + (dir / "whole.h5").string() + " --out " +
          (dir / "bad.h5").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("not a shard"), std::string::npos) << r.output;
  ASSERT_EQ(run(kData + " simulate --quiet --rig " + kRig + " --scenes " + kScenes +
                " --scene-set count=7 --scene-set seed=99 --shard 1/3 --out " + (dir / "other1.h5").string())
                .code,
            0);
  r = run(kData + " merge --quiet " + (dir / "s0.h5").string() + " " + (dir / "other1.h5").string() + " " +
          (dir / "s2.h5").string() + " --out " + (dir / "bad.h5").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("not a shard of the same run"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir / "bad.h5"));
  // A dynamic sequence shards frame by frame the same way.
  const std::string seq = kData + " simulate --quiet --rig " + kRig + " --scenes " + kScenes + " --sequence 5";
  ASSERT_EQ(run(seq + " --out " + (dir / "seq.h5").string()).code, 0);
  for (int i = 0; i < 2; ++i)
    ASSERT_EQ(
        run(seq + " --shard " + std::to_string(i) + "/2 --out " + (dir / ("q" + std::to_string(i) + ".h5")).string())
            .code,
        0);
  ASSERT_EQ(run(kData + " merge --quiet " + (dir / "q1.h5").string() + " " + (dir / "q0.h5").string() + " --out " +
                (dir / "seq_merged.h5").string())
                .code,
            0);
  EXPECT_EQ(run("cmp " + (dir / "seq.h5").string() + " " + (dir / "seq_merged.h5").string()).code, 0);

  r = run(sim + " --shard 3/3 --out " + (dir / "bad.h5").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("0 <= I < N"), std::string::npos) << r.output;
  r = run(sim + " --shard 8/9 --out " + (dir / "bad.h5").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("at most 7 shards"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir / "bad.h5"));
}
