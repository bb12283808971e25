#include <gtest/gtest.h>
#include <unistd.h>

#include <yaml-cpp/yaml.h>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>

#include "data/dataset.h"
#include "data/import.h"
#include "data/inspect.h"
#include "data/manifest.h"
#include "data/simulate.h"
#include "fpp/image_io.h"
#include "fuzz/h5_fuzz_file.h"
#include "fuzz/layouts.h"
#include "scratch_dir.h"
#include "util/atomic_file.h"
#include "util/error.h"

using namespace hsure;
using namespace hsure::data;
namespace fs = std::filesystem;

namespace {
const std::string kRig = HSURE_SOURCE_DIR "/configs/rigs/cpu-128.yaml";
const std::string kScenes = HSURE_SOURCE_DIR "/configs/scenes/demo.yaml";

const fs::path kScratch = hsure::test::scratch_dir("hsure_test_dataset");
fs::path tmp_dir(const std::string& name) {
  const fs::path d = kScratch / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

SimulateSummary simulate_to(const fs::path& out, int count, const std::string& dump = "") {
  SimulateOptions o;
  o.out = out.string();
  o.progress = false;
  o.dump_frames = dump;
  return simulate(RigConfig::Load(kRig), SceneConfig::Load(kScenes, {"count=" + std::to_string(count)}), o);
}

bool equal_maps(cv::Mat a, cv::Mat b) {
  if (a.size() != b.size() || a.type() != b.type()) return false;
  if (a.depth() == CV_32F) {
    // NaN == NaN here: compare the bit patterns.
    a = a.reshape(1);
    b = b.reshape(1);
    return std::memcmp(a.data, b.data, a.total() * a.elemSize()) == 0;
  }
  return cv::norm(a, b, cv::NORM_INF) == 0;
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Dataset, BitwiseIdenticalWhateverTheThreadCount) {
  const fs::path d = tmp_dir("threads");
  const int saved = cv::getNumThreads();
  cv::setNumThreads(1);
  simulate_to(d / "one.h5", 3);
  cv::setNumThreads(2);
  simulate_to(d / "two.h5", 3);
  cv::setNumThreads(saved);
  EXPECT_EQ(read_file_bytes((d / "one.h5").string()), read_file_bytes((d / "two.h5").string()));
}

TEST(Dataset, SchemaRoundTripAndReadableWithH5py) {
  const fs::path d = tmp_dir("schema");
  simulate_to(d / "ds.h5", 10);
  const DatasetReader r((d / "ds.h5").string());
  EXPECT_EQ(r.size(), 10);
  EXPECT_EQ(r.info().kind, "simulated");
  EXPECT_EQ(r.info().size, cv::Size(128, 128));
  EXPECT_EQ(r.info().fringes.fringe_counts, (std::vector<double>{32, 8, 1}));
  EXPECT_EQ(r.info().fringes.psp_steps, (std::vector<int>{9, 6, 6}));
  int counts[3] = {0, 0, 0};
  for (auto s : r.split()) counts[s]++;
  EXPECT_EQ(counts[0], 8);
  EXPECT_EQ(counts[1], 1);
  EXPECT_EQ(counts[2], 1);
  EXPECT_EQ(r.frequency_index("mid"), 1);
  EXPECT_NE(error_of([&] { r.frequency_index("ultra"); }).find("has no frequency 'ultra'"), std::string::npos);
  // Stored labels are the definitions: N*^2 + D*^2 = modulation^2.
  const cv::Mat n = r.map("/n_star", 4, 0), dd = r.map("/d_star", 4, 0), m = r.map("/modulation", 4, 0);
  cv::Mat r2 = n.mul(n) + dd.mul(dd) - m.mul(m);
  EXPECT_LT(cv::norm(r2, cv::NORM_INF), 1e-5);
  const fpp::Calibration calib = fpp::calibration_from_yaml(r.info().calibration_yaml, "dataset");
  EXPECT_EQ(calib.camera.size, cv::Size(128, 128));
  EXPECT_NE(r.scene_json(3).find("\"objects\""), std::string::npos);
  EXPECT_EQ(r.seed(3), scene_seed(1, 3));

  EXPECT_EQ(std::system((HSURE_PYTHON " " HSURE_SOURCE_DIR "/tests/reference/dataset_layout.py " +
                         (d / "ds.h5").string() + " 10")
                            .c_str()),
            0);
  const auto report = inspect_dataset((d / "ds.h5").string());
  EXPECT_EQ(report["scenes"], 10);
  EXPECT_LT(report["frequencies"][0]["psp_wrapped_mae_rad"].get<double>(), 0.05);
}

TEST(Dataset, TheMaskOfASimulatedSceneHasTruthOnEveryPixel) {
  // docs/dataset.md's example, err[mask > 0], must give a number: wherever
  // the composite mask is set the truth phase and height are finite, the
  // pixel centre is lit, and the mask is not empty.
  const fs::path d = tmp_dir("mask_truth");
  simulate_to(d / "ds.h5", 4);
  const DatasetReader r((d / "ds.h5").string());
  for (int s = 0; s < r.size(); ++s) {
    const cv::Mat mask = r.mask(s), shadow = r.map_u8("/truth/shadow", s);
    const GroundTruth t = r.truth(s);
    ASSERT_GT(cv::countNonZero(mask), 0) << s;
    int bad = 0;
    for (int y = 0; y < mask.rows; ++y)
      for (int x = 0; x < mask.cols; ++x) {
        if (!mask.at<uchar>(y, x)) continue;
        bool ok = shadow.at<uchar>(y, x) == 0 && std::isfinite(t.height_mm.at<float>(y, x));
        for (const auto& phase : t.phase) ok = ok && std::isfinite(phase.at<float>(y, x));
        bad += !ok;
      }
    EXPECT_EQ(bad, 0) << "scene " << s;
  }
}

TEST(Dataset, ImportOfDumpedCapturesEqualsTheSimulation) {
  const fs::path d = tmp_dir("import");
  simulate_to(d / "sim.h5", 3, (d / "frames").string());
  ASSERT_TRUE(fs::exists(d / "frames" / "manifest.yaml"));
  import_captures((d / "frames" / "manifest.yaml").string(), (d / "imported.h5").string(), false);
  const DatasetReader a((d / "sim.h5").string()), b((d / "imported.h5").string());
  ASSERT_EQ(b.size(), 3);
  EXPECT_EQ(b.info().kind, "imported");
  EXPECT_FALSE(b.info().has_truth);
  for (int s = 0; s < 3; ++s) {
    EXPECT_TRUE(equal_maps(a.hfcf(s), b.hfcf(s))) << s;
    // The import has no truth, so it cannot drop the pixels the simulator
    // drops for being lit only in part: its mask holds the simulated one and
    // differs from it only there (shadow edges, a few percent of the mask).
    const cv::Mat sim = a.mask(s), imp = b.mask(s);
    EXPECT_EQ(cv::countNonZero(sim & ~imp), 0) << s;
    const int extra = cv::countNonZero(imp & ~sim);
    EXPECT_LT(extra, 0.05 * cv::countNonZero(sim)) << s;
    EXPECT_TRUE(equal_maps(a.map("/height_psp_mm", s), b.map("/height_psp_mm", s))) << s;
    for (int f = 0; f < 3; ++f)
      for (const char* name : {"/n_star", "/d_star", "/modulation", "/phase_psp"})
        EXPECT_TRUE(equal_maps(a.map(name, s, f), b.map(name, s, f))) << name << " scene " << s << " freq " << f;
  }
}

TEST(Dataset, ImportRejectsBadCapturesAndWritesNothing) {
  const fs::path d = tmp_dir("import_bad");
  simulate_to(d / "sim.h5", 1, (d / "frames").string());
  const std::string manifest = (d / "frames" / "manifest.yaml").string();
  const YAML::Node good = YAML::LoadFile(manifest);
  auto try_import = [&](const YAML::Node& m) {
    const std::string path = (d / "frames" / "variant.yaml").string();
    std::ofstream(path) << YAML::Dump(m);
    const std::string out = (d / "out.h5").string();
    const std::string err = error_of([&] { import_captures(path, out, false); });
    EXPECT_FALSE(fs::exists(out));
    for (const auto& e : fs::directory_iterator(d)) EXPECT_EQ(e.path().string().find("partial"), std::string::npos);
    return err;
  };
  YAML::Node m = YAML::Clone(good);
  m["scenes"][0]["psp"]["high"]["frames"][4] = "scene_00000/missing.png";
  EXPECT_NE(try_import(m).find("missing.png"), std::string::npos);

  m = YAML::Clone(good);
  m["scenes"][0]["psp"]["mid"]["frames"].remove(5);
  EXPECT_NE(try_import(m).find("has 5 mid frames but the rig's fringe set has 6 steps"), std::string::npos);

  fpp::write_png8((d / "frames" / "small.png").string(), cv::Mat::zeros(64, 64, CV_8U));
  m = YAML::Clone(good);
  m["scenes"][0]["psp"]["low"]["frames"][0] = "small.png";
  const std::string size_err = try_import(m);
  EXPECT_NE(size_err.find("small.png' is 64x64"), std::string::npos) << size_err;

  std::ofstream(d / "frames" / "corrupt.png") << "not an image";
  m = YAML::Clone(good);
  m["scenes"][0]["hfcf"] = "corrupt.png";
  EXPECT_NE(try_import(m).find("corrupt.png"), std::string::npos);

  m = YAML::Clone(good);
  m["scenes"][0]["psp"].remove("low");
  EXPECT_NE(try_import(m).find("no PSP frames for the low frequency"), std::string::npos);

  // A misspelt frequency is named, not ignored.
  m = YAML::Clone(good);
  m["scenes"][0]["psp"]["lwo"] = m["scenes"][0]["psp"]["low"];
  EXPECT_NE(try_import(m).find("lists PSP frames for 'lwo', which is not a frequency"), std::string::npos);
}

// The manifest's one owner: what the simulator writes reads back as the
// same document, every key; shift_sign -1 lists the +2 pi m / M sequence
// in the order 0, M-1, ..., 1; unknown keys are refused.
TEST(Dataset, TheCaptureManifestRoundTripsAndReordersNegativeShifts) {
  const fs::path d = tmp_dir("manifest");
  simulate_to(d / "sim.h5", 1, (d / "frames").string());
  const std::string path = (d / "frames" / "manifest.yaml").string();
  const CaptureManifest m = CaptureManifest::Load(path);
  ASSERT_EQ(m.scenes.size(), 1u);
  ASSERT_EQ(m.scenes[0].psp.size(), 3u);
  EXPECT_EQ(m.crop, "none");
  EXPECT_EQ(m.output.size(), 2u);
  const std::string again = (d / "frames" / "again.yaml").string();
  std::ofstream(again) << m.ToYaml();
  const CaptureManifest back = CaptureManifest::Load(again);
  EXPECT_EQ(back.ToYaml(), m.ToYaml());
  EXPECT_EQ(YAML::Dump(YAML::Load(m.ToYaml())), YAML::Dump(YAML::LoadFile(path)));
  EXPECT_EQ(back.labels.amplitude_threshold, m.labels.amplitude_threshold);
  EXPECT_EQ(back.scenes[0].psp[1].frames, m.scenes[0].psp[1].frames);

  CaptureManifest negative = m;
  negative.scenes[0].psp[0].shift_sign = -1;
  const auto plus = m.psp_frames(m.scenes[0], "high"), minus = negative.psp_frames(negative.scenes[0], "high");
  const std::size_t steps = plus.size();
  ASSERT_GE(steps, 3u);
  for (std::size_t k = 0; k < steps; ++k) EXPECT_EQ(minus[k], plus[(steps - k) % steps]) << k;
  EXPECT_EQ(plus[0], (d / "frames" / m.scenes[0].psp[0].frames[0]).string());

  YAML::Node bad = YAML::LoadFile(path);
  bad["preprocess"]["crp"] = "none";
  std::ofstream(again) << YAML::Dump(bad);
  EXPECT_NE(error_of([&] { CaptureManifest::Load(again); }).find("crp"), std::string::npos);
}

TEST(Dataset, CorruptOrForeignFilesGetClearErrors) {
  const fs::path d = tmp_dir("corrupt");
  std::ofstream(d / "junk.h5") << "junk";
  EXPECT_NE(error_of([&] { DatasetReader((d / "junk.h5").string()); }).find("not an HDF5 file"), std::string::npos);
  EXPECT_NE(error_of([&] { DatasetReader((d / "none.h5").string()); }).find("does not exist"), std::string::npos);
}

TEST(Dataset, AFileThatDeclaresHugeSizesIsRefusedBeforeAnythingIsRead) {
  // The generator of the fuzz suite (tests/fuzz): zero bytes write a valid
  // dataset; the bytes below give /hfcf 2^31 scenes (declared, not written).
  const std::string path = (fs::temp_directory_path() / ("hsure_huge_" + std::to_string(::getpid()) + ".h5")).string();
  const std::uint8_t valid[1] = {0}, huge[] = {0, 0, 0, 0, 13, 0, 3};
  for (const bool is_huge : {false, true}) {
    fuzz::ByteReader in(is_huge ? huge : valid, is_huge ? sizeof huge : 0);
    const fuzz::Sizes sizes = fuzz::read_sizes(in);
    fuzz::write_h5(path, in, sizes, fuzz::dataset_maps(), fuzz::dataset_attrs(sizes));
    if (!is_huge) {
      EXPECT_EQ(data::DatasetReader(path).size(), 2);
      continue;
    }
    try {
      data::DatasetReader r(path);
      ADD_FAILURE() << "a dataset of 2^31 scenes was accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("at most 10000000 scenes"), std::string::npos) << e.what();
    }
  }
  fs::remove(path);
}

TEST(Dataset, SequenceFramesAreAllTestWithObjectLabels) {
  const fs::path d = tmp_dir("sequence");
  SimulateOptions o;
  o.out = (d / "seq.h5").string();
  o.progress = false;
  o.sequence = 3;
  simulate(RigConfig::Load(kRig), SceneConfig::Load(kScenes), o);
  const DatasetReader r(o.out);
  EXPECT_EQ(r.size(), 3);
  EXPECT_EQ(r.info().sequence_frames, 3);
  for (auto s : r.split()) EXPECT_EQ(s, kTest);
  double max_label = 0;
  cv::minMaxLoc(r.map_u8("/truth/object_id", 0) & (r.map_u8("/truth/object_id", 0) != 255), nullptr, &max_label);
  EXPECT_EQ(max_label, 2);
}
