// hsure-train end to end, as a user runs it, including a real kill and --resume.
#include <gtest/gtest.h>

#include "run_command.h"
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "train/trainer.h"

namespace fs = std::filesystem;
using namespace hsure;

namespace {
const std::string kData = HSURE_DATA_EXE, kTrain = HSURE_TRAIN_EXE;

using test::CommandResult;
CommandResult run(const std::string& args) { return test::run_command(args); }

fs::path dir() {
  static const fs::path d = [] {
    const fs::path p = fs::temp_directory_path() / ("hsure_train_cli_" + std::to_string(::getpid()));
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
  }();
  return d;
}

std::string dataset() {
  static const std::string path = [] {
    const std::string p = (dir() / "ds.h5").string();
    const auto r = run(kData + " simulate --quiet --rig " HSURE_SOURCE_DIR "/configs/rigs/cpu-128.yaml --scenes " HSURE_SOURCE_DIR
                       "/configs/scenes/demo.yaml --scene-set count=12 --out " + p);
    EXPECT_EQ(r.code, 0) << r.output;
    return p;
  }();
  return path;
}

const std::string kTiny =
    " --config " HSURE_SOURCE_DIR "/configs/cpu-demo.yaml --set model.width=4 --set model.depth=2 --set schedule.T_0=2 "
    "--set 'train.snapshots=[2, 4, 6]' --set train.epochs=6 --quiet";

std::vector<torch::Tensor> weights(const fs::path& p) {
  std::vector<torch::Tensor> w;
  for (const auto& t : hsure::train::load_snapshot(p.string()).net->parameters()) w.push_back(t.detach().clone());
  return w;
}
}  // namespace

TEST(TrainCli, TrainsAndWritesTheDocumentedRunDirectory) {
  const fs::path out = dir() / "run";
  const auto r = run(kTrain + " --data " + dataset() + " --freq mid --out " + out.string() + kTiny + " --threads 1");
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* f : {"config.yaml", "run.json", "metrics.jsonl", "metrics.csv", "train.log", "checkpoints/last.pt",
                        "checkpoints/best.pt", "snapshots/epoch_0002.pt", "snapshots/epoch_0004.pt", "snapshots/epoch_0006.pt"})
    EXPECT_TRUE(fs::exists(out / f)) << f;
  const auto run_json = nlohmann::json::parse(std::ifstream(out / "run.json"));
  EXPECT_EQ(run_json["frequency"], "mid");
  EXPECT_EQ(run_json["status"], "completed");
  EXPECT_EQ(run_json["input_size"], nlohmann::json({128, 128}));
  std::ifstream cfg(out / "config.yaml");
  const std::string text((std::istreambuf_iterator<char>(cfg)), {});
  EXPECT_NE(text.find("width: 4"), std::string::npos);
}

TEST(TrainCli, KilledRunResumesToTheSameSnapshots) {
  const fs::path whole = dir() / "whole", killed = dir() / "killed";
  ASSERT_EQ(run(kTrain + " --data " + dataset() + " --freq high --out " + whole.string() + kTiny + " --threads 1").code, 0);
  const fs::path pid_file = dir() / "pid";
  std::system((kTrain + " --data " + dataset() + " --freq high --out " + killed.string() + kTiny +
               " --threads 1 > /dev/null 2>&1 & echo $! > " + pid_file.string())
                  .c_str());
  std::string pid;
  std::ifstream(pid_file) >> pid;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (!fs::exists(killed / "checkpoints" / "last.pt") && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::system(("kill -9 " + pid + " 2>/dev/null; sleep 0.2").c_str());
  const auto r = run(kTrain + " --data " + dataset() + " --freq high --out " + killed.string() + " --resume --quiet --threads 1");
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* s : {"snapshots/epoch_0002.pt", "snapshots/epoch_0004.pt", "snapshots/epoch_0006.pt"}) {
    const auto a = weights(whole / s), b = weights(killed / s);
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t i = 0; i < a.size(); ++i) ASSERT_TRUE(torch::equal(a[i], b[i])) << s << " parameter " << i;
  }
}

TEST(TrainCli, BadRequestsFailWithClearMessages) {
  const fs::path out = dir() / "bad";
  auto r = run(kTrain + " --data " + dataset() + " --freq ultra --out " + out.string() + kTiny);
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("has no frequency 'ultra'"), std::string::npos) << r.output;
  r = run(kTrain + " --data " + dataset() + " --freq high --out " + out.string() + kTiny + " --set train.epoch=3");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("unknown configuration key: 'train.epoch'"), std::string::npos) << r.output;
  r = run(kTrain + " --data " + dataset() + " --freq high --out " + out.string() + kTiny + " --set 'data.input_size=[912, 912]'");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("data.input_size"), std::string::npos) << r.output;
  r = run(kTrain + " --data " + dataset() + " --freq high --out " + (dir() / "nothing").string() + " --resume");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("nothing to resume"), std::string::npos) << r.output;
}
