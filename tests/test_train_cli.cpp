// hsure-train end to end, as a user runs it, including a real kill and --resume.
#include <gtest/gtest.h>

#include <unistd.h>
#include "run_command.h"

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <thread>

#include "model/run_directory.h"
#include "scratch_dir.h"
#include "train/trainer.h"

namespace fs = std::filesystem;
using namespace hsure;

namespace {
const std::string kData = HSURE_DATA_EXE, kTrain = HSURE_TRAIN_EXE;

using test::CommandResult;
CommandResult run(const std::string& args) { return test::run_command(args); }

const fs::path kScratch = hsure::test::scratch_dir("hsure_train_cli");
fs::path dir() {
  static const fs::path d = [] {
    const fs::path& p = kScratch;
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
  }();
  return d;
}

std::string dataset() {
  static const std::string path = [] {
    const std::string p = (dir() / "ds.h5").string();
    const auto r =
        run(kData +
            " simulate --quiet --rig " HSURE_SOURCE_DIR "/configs/rigs/cpu-128.yaml --scenes " HSURE_SOURCE_DIR
            "/configs/scenes/demo.yaml --scene-set count=12 --out " +
            p);
    EXPECT_EQ(r.code, 0) << r.output;
    return p;
  }();
  return path;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

const std::string kTiny = " --config " HSURE_SOURCE_DIR
                          "/configs/cpu-demo.yaml --set model.width=4 --set model.depth=2 --set schedule.T_0=2 "
                          "--set 'train.snapshots=[2, 4, 6]' --set train.epochs=6 --quiet";

std::vector<torch::Tensor> weights(const fs::path& p) {
  std::vector<torch::Tensor> w;
  for (const auto& t : hsure::train::load_snapshot(p.string()).net->parameters()) w.push_back(t.detach().clone());
  return w;
}
// The files docs/training.md lists under "Run directory": the first word of
// each line of its code block that starts in the first column.
std::vector<std::string> documented_run_layout() {
  std::istringstream in(slurp(HSURE_SOURCE_DIR "/docs/training.md"));
  std::string line;
  while (std::getline(in, line) && line != "## Run directory") {
  }
  std::getline(in, line);
  EXPECT_EQ(line, "```") << "docs/training.md: no code block under '## Run directory'";
  std::vector<std::string> files;
  while (std::getline(in, line) && line != "```")
    if (!line.empty() && line[0] != ' ') files.push_back(line.substr(0, line.find(' ')));
  return files;
}
}  // namespace

TEST(TrainCli, TrainsAndWritesTheDocumentedRunDirectory) {
  const fs::path out = dir() / "run";
  const auto r = run(kTrain + " --data " + dataset() + " --freq mid --out " + out.string() + kTiny + " --threads 1");
  ASSERT_EQ(r.code, 0) << r.output;
  // The layout's one owner against the docs' list and the run: every entry
  // of the layout is there (but the recalibration, which hsure-eval adds
  // later), and nothing else is (but the writer's lock).
  const std::vector<std::string> layout = hsure::model::RunDirectory::layout();
  EXPECT_EQ(documented_run_layout(), layout);
  std::set<std::string> expected = {".lock", "snapshots/epoch_0002.pt", "snapshots/epoch_0004.pt",
                                    "snapshots/epoch_0006.pt"};
  for (const auto& f : layout)
    if (f.find("NNNN") == std::string::npos && f != "recalibration.json") expected.insert(f);
  std::set<std::string> present;
  for (const auto& e : fs::recursive_directory_iterator(out))
    if (e.is_regular_file()) present.insert(fs::relative(e.path(), out).generic_string());
  EXPECT_EQ(present, expected);
  const hsure::model::RunDirectory run_dir(out);
  EXPECT_EQ(run_dir.read_info().snapshots, std::vector<std::string>({hsure::model::RunDirectory::snapshot_name(2),
                                                                     hsure::model::RunDirectory::snapshot_name(4),
                                                                     hsure::model::RunDirectory::snapshot_name(6)}));
  const auto run_json = nlohmann::json::parse(std::ifstream(out / "run.json"));
  EXPECT_EQ(run_json["frequency"], "mid");
  EXPECT_EQ(run_json["status"], "completed");
  EXPECT_EQ(run_json["input_size"], nlohmann::json({128, 128}));
  // The code that made the run, as --version prints it.
  const auto version = run(kTrain + " --version");
  ASSERT_EQ(version.code, 0) << version.output;
  const std::string commit = run_json["git_commit"].get<std::string>();
  EXPECT_FALSE(commit.empty());
  EXPECT_NE(version.output.find("hsure " + run_json["hsure_version"].get<std::string>() + " (commit " + commit + ")"),
            std::string::npos)
      << version.output;
  std::ifstream cfg(out / "config.yaml");
  const std::string text((std::istreambuf_iterator<char>(cfg)), {});
  EXPECT_NE(text.find("width: 4"), std::string::npos);
  // --print-config: what a run of the same arguments would hold, without
  // training (the finished run in --out is left alone); another setting
  // gives another text, and a resumed run's configuration is its own.
  const auto printed =
      run(kTrain + " --data " + dataset() + " --freq mid --out " + out.string() + kTiny + " --print-config");
  ASSERT_EQ(printed.code, 0) << printed.output;
  EXPECT_EQ(printed.output, text);
  const auto other = run(kTrain + " --data " + dataset() + " --freq mid --out " + out.string() + kTiny +
                         " --set train.epochs=7 --print-config");
  ASSERT_EQ(other.code, 0) << other.output;
  EXPECT_NE(other.output, text);
  EXPECT_NE(other.output.find("epochs: 7"), std::string::npos) << other.output;
  const auto resumed =
      run(kTrain + " --data " + dataset() + " --freq mid --out " + out.string() + " --resume --print-config");
  EXPECT_NE(resumed.code, 0);
  EXPECT_NE(resumed.output.find("config.yaml"), std::string::npos) << resumed.output;
  EXPECT_EQ(slurp(out / "config.yaml"), text);
}

TEST(TrainCli, KilledRunResumesToTheSameSnapshots) {
  const fs::path whole = dir() / "whole", killed = dir() / "killed";
  ASSERT_EQ(run(kTrain + " --data " + dataset() + " --freq high --out " + whole.string() + kTiny + " --threads 1").code,
            0);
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
  // Each log record reached the disk when it was written.
  const std::string before = slurp(killed / "train.log");
  EXPECT_NE(before.find("epoch 1: loss"), std::string::npos) << before;
  const auto r =
      run(kTrain + " --data " + dataset() + " --freq high --out " + killed.string() + " --resume --quiet --threads 1");
  ASSERT_EQ(r.code, 0) << r.output;
  // --resume appends to the log: the killed part is still there.
  const std::string after = slurp(killed / "train.log");
  EXPECT_EQ(after.rfind(before, 0), 0u) << after;
  EXPECT_NE(after.find("resumed from"), std::string::npos) << after;
  for (const char* s : {"snapshots/epoch_0002.pt", "snapshots/epoch_0004.pt", "snapshots/epoch_0006.pt"}) {
    const auto a = weights(whole / s), b = weights(killed / s);
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t i = 0; i < a.size(); ++i) ASSERT_TRUE(torch::equal(a[i], b[i])) << s << " parameter " << i;
  }
}

// The allocator (util/malloc_tuning.h) changes where memory comes from, never
// a result: with jemalloc filling every new block with junk and giving every
// freed page back at once (MALLOC_CONF), the snapshots are bitwise those of
// the linked-in settings; no computation reads memory it did not write.
TEST(TrainCli, TheAllocatorsSettingsDoNotChangeTheSnapshots) {
  const fs::path kept = dir() / "alloc_kept", junk = dir() / "alloc_junk";
  ASSERT_EQ(run(kTrain + " --data " + dataset() + " --freq high --out " + kept.string() + kTiny + " --threads 2").code,
            0);
  const auto r = run("MALLOC_CONF=junk:true,dirty_decay_ms:0,muzzy_decay_ms:0,thp:never " + kTrain + " --data " +
                     dataset() + " --freq high --out " + junk.string() + kTiny + " --threads 2");
  ASSERT_EQ(r.code, 0) << r.output;
  for (const char* s : {"snapshots/epoch_0002.pt", "snapshots/epoch_0006.pt"}) {
    const auto a = weights(kept / s), b = weights(junk / s);
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t i = 0; i < a.size(); ++i) ASSERT_TRUE(torch::equal(a[i], b[i])) << s << " parameter " << i;
  }
}

TEST(TrainCli, KeepingTheSplitsInMemoryDoesNotChangeTheSnapshots) {
  const fs::path kept = dir() / "cache_kept", read = dir() / "cache_read";
  auto r = run(kTrain + " --data " + dataset() + " --freq high --out " + kept.string() + kTiny + " --threads 2");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("keeping the train split in memory"), std::string::npos) << r.output;
  r = run(kTrain + " --data " + dataset() + " --freq high --out " + read.string() + kTiny +
          " --threads 2 --set data.cache_mb=0");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("reading the train split from the file for every batch"), std::string::npos) << r.output;
  for (const char* s : {"snapshots/epoch_0002.pt", "snapshots/epoch_0006.pt"}) {
    const auto a = weights(kept / s), b = weights(read / s);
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
  r = run(kTrain + " --data " + dataset() + " --freq high --out " + out.string() + kTiny +
          " --set 'data.input_size=[912, 912]'");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("data.input_size"), std::string::npos) << r.output;
  r = run(kTrain + " --data " + dataset() + " --freq high --out " + out.string() + kTiny + " --set data.cache_mb=-2");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("data.cache_mb must be -1"), std::string::npos) << r.output;
  // A refused configuration leaves no run directory behind.
  const fs::path refused = dir() / "refused";
  r = run(kTrain + " --data " + dataset() + " --freq high --out " + refused.string() + kTiny + " --set train.epochs=3");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("train.snapshots lists epoch 4 but train.epochs is 3"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(refused)) << "a refused run left " << refused;
  r = run(kTrain + " --data " + dataset() + " --freq high --out " + (dir() / "nothing").string() + " --resume");
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("nothing to resume"), std::string::npos) << r.output;
}

namespace {

int port_for(int k) { return 21000 + static_cast<int>((::getpid() * 7 + k) % 20000); }

std::string rank_env(int rank, int world, int port) {
  return "MASTER_ADDR=127.0.0.1 MASTER_PORT=" + std::to_string(port) + " WORLD_SIZE=" + std::to_string(world) +
         " RANK=" + std::to_string(rank) + " LOCAL_RANK=" + std::to_string(rank) +
         " LOCAL_WORLD_SIZE=" + std::to_string(world) + " ";
}

// Starts `env_vars cmd` in the background; its pid (the command itself, via
// exec) and, when it ends, its exit code land in files named after `tag`.
void start(const std::string& env_vars, const std::string& cmd, const fs::path& tag) {
  const std::string t = tag.string();
  std::ofstream(t + ".sh") << "echo $$ > " << t << ".pid\nexec env " << env_vars << cmd << "\n";
  std::system(("(sh " + t + ".sh > " + t + ".log 2>&1; echo $? > " + t + ".rc) &").c_str());
}

// Waits for the exit code file of start(); -1 when it does not come in time.
int wait_rc(const fs::path& tag, double seconds) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < deadline) {
    std::ifstream in(tag.string() + ".rc");
    int rc = -1;
    if (in >> rc) return rc;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return -1;
}

std::vector<torch::Tensor> state_of(const fs::path& snapshot) {
  std::vector<torch::Tensor> s;
  auto net = hsure::train::load_snapshot(snapshot.string()).net;
  for (const auto& t : net->parameters()) s.push_back(t.detach().clone());
  for (const auto& t : net->buffers()) s.push_back(t.detach().clone());
  return s;
}

const std::string kDistTiny =
    kTiny +
    " --set train.epochs=3 --set 'train.snapshots=[2, 3]' --set precision.cpu=fp32 --threads 1 --dist-timeout 60";

}  // namespace

TEST(TrainCli, TwoGlooProcessesEqualOneProcessAccumulatingTheSameMicroBatches) {
  const fs::path two = dir() / "two", one = dir() / "one", other = dir() / "rank1_out";
  const int port = port_for(1);
  // Rank 1 gets another --out: it must write nothing there.
  start(rank_env(1, 2, port), kTrain + " --data " + dataset() + " --freq high --out " + other.string() + kDistTiny,
        dir() / "two_r1");
  const auto r0 =
      run(rank_env(0, 2, port) + kTrain + " --data " + dataset() + " --freq high --out " + two.string() + kDistTiny);
  ASSERT_EQ(r0.code, 0) << r0.output;
  ASSERT_EQ(wait_rc(dir() / "two_r1", 60), 0) << slurp(dir() / "two_r1.log");
  EXPECT_FALSE(fs::exists(other)) << "only rank 0 writes";
  EXPECT_NE(r0.output.find("2 process(es) x 1 micro-batch(es)"), std::string::npos) << r0.output;

  const auto r1 = run(kTrain + " --data " + dataset() + " --freq high --out " + one.string() + kDistTiny +
                      " --set train.accumulation=2");
  ASSERT_EQ(r1.code, 0) << r1.output;
  for (const char* snap : {"snapshots/epoch_0002.pt", "snapshots/epoch_0003.pt"}) {
    const auto a = state_of(two / snap), b = state_of(one / snap);
    ASSERT_EQ(a.size(), b.size());
    double worst = 0;
    for (std::size_t i = 0; i < a.size(); ++i)
      worst = std::max(worst, (a[i].to(torch::kFloat64) - b[i].to(torch::kFloat64)).abs().max().item<double>());
    // Weights and batch-norm running statistics alike.
    EXPECT_LT(worst, 1e-6) << snap;
  }
  // The runs are not trivially equal: the weights moved and a 1-process run without accumulation differs.
  const auto r2 = run(kTrain + " --data " + dataset() + " --freq high --out " + (dir() / "plain").string() + kDistTiny);
  ASSERT_EQ(r2.code, 0) << r2.output;
  const auto a = state_of(two / "snapshots/epoch_0003.pt"), p = state_of(dir() / "plain/snapshots/epoch_0003.pt");
  EXPECT_GT((a[0] - p[0]).abs().max().item<double>(), 1e-4);
  const auto m1 = nlohmann::json::parse(slurp(two / "run.json")), m2 = nlohmann::json::parse(slurp(one / "run.json"));
  EXPECT_EQ(m1["world_size"], 2);
  EXPECT_EQ(m2["accumulation"], 2);
  // As close as the weights it is computed from (the all-reduce and the
  // accumulation add the same gradients in another order).
  EXPECT_NEAR(m1["best_val"].get<double>(), m2["best_val"].get<double>(),
              1e-6 * std::max(1.0, std::abs(m1["best_val"].get<double>())));

  // --resume needs the same micro-batches per step.
  const auto bad = run(kTrain + " --data " + dataset() + " --freq high --out " + two.string() +
                       " --resume --quiet --threads 1 --set train.epochs=4");
  EXPECT_NE(bad.code, 0);
  EXPECT_NE(bad.output.find("--set train.accumulation=2"), std::string::npos) << bad.output;
  // The group resumes too, and either way across: the 2-process run continued by one accumulating
  // process equals the accumulating run continued by 2 processes.
  const std::string more =
      " --resume --quiet --threads 1 --dist-timeout 60 --set train.epochs=4 "
      "--set 'train.snapshots=[2, 3, 4]'";
  const auto good = run(kTrain + " --data " + dataset() + " --freq high --out " + two.string() + more +
                        " --set train.accumulation=2");
  ASSERT_EQ(good.code, 0) << good.output;
  start(rank_env(1, 2, port + 1),
        kTrain + " --data " + dataset() + " --freq high --out " + one.string() + more + " --set train.accumulation=1",
        dir() / "resume_r1");
  const auto g0 = run(rank_env(0, 2, port + 1) + kTrain + " --data " + dataset() + " --freq high --out " +
                      one.string() + more + " --set train.accumulation=1");
  ASSERT_EQ(g0.code, 0) << g0.output;
  ASSERT_EQ(wait_rc(dir() / "resume_r1", 60), 0) << slurp(dir() / "resume_r1.log");
  EXPECT_NE(g0.output.find("resumed from"), std::string::npos) << g0.output;
  const auto x = state_of(two / "snapshots/epoch_0004.pt"), y = state_of(one / "snapshots/epoch_0004.pt");
  double worst = 0;
  for (std::size_t i = 0; i < x.size(); ++i)
    worst = std::max(worst, (x[i].to(torch::kFloat64) - y[i].to(torch::kFloat64)).abs().max().item<double>());
  EXPECT_LT(worst, 1e-6);
}

TEST(TrainCli, ADeadOrHungRankMakesTheOtherFailWithinTheTimeout) {
  const std::string long_run = kTiny + " --set train.epochs=500 --set precision.cpu=fp32 --threads 1";
  for (const std::string signal : {"KILL", "STOP"}) {
    const fs::path out = dir() / ("fail_" + signal), tag0 = dir() / ("fail0_" + signal),
                   tag1 = dir() / ("fail1_" + signal);
    const int port = port_for(signal == "KILL" ? 2 : 3);
    const double timeout_s = 4;
    const std::string common = kTrain + " --data " + dataset() + " --freq low --out " + out.string() + long_run +
                               " --dist-timeout " + std::to_string(timeout_s);
    start(rank_env(1, 2, port), common, tag1);
    start(rank_env(0, 2, port), common, tag0);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (!fs::exists(out / "metrics.jsonl") && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    ASSERT_TRUE(fs::exists(out / "metrics.jsonl")) << slurp(tag0.string() + ".log");
    const std::string pid = slurp(tag1.string() + ".pid");
    const auto t_kill = std::chrono::steady_clock::now();
    std::system(("kill -" + signal + " " + pid).c_str());
    const int rc = wait_rc(tag0, 3 * timeout_s + 10);
    const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_kill).count();
    std::system(("kill -9 " + pid + " 2>/dev/null").c_str());
    EXPECT_NE(rc, 0) << signal;
    EXPECT_NE(rc, -1) << signal << ": rank 0 still running " << waited << " s after rank 1 was stopped";
    EXPECT_LT(waited, timeout_s + 6) << signal;
    const std::string log = slurp(tag0.string() + ".log");
    EXPECT_NE(log.find("rank 0 of 2"), std::string::npos) << log;
    EXPECT_NE(log.find("another rank died, or did not reach it within the"), std::string::npos) << log;
  }
}

TEST(TrainCli, ALoneRankGivesUpWithinTheTimeoutWithOneMessage) {
  // Rank 0 serves the store and waits for a rank that never comes; rank 1
  // finds no store. Either way one deadline bounds the whole rendezvous, and
  // the message is ours alone (no glog notice or c10d copy of it).
  for (int rank : {0, 1}) {
    const fs::path out = dir() / ("alone" + std::to_string(rank)), tag = dir() / ("alone_tag" + std::to_string(rank));
    // Long enough that one deadline (S plus a few seconds to start and end
    // the process) and the old once-per-phase waits (2 S + 1) fall apart.
    const double timeout_s = 6;
    start(rank_env(rank, 2, port_for(10 + rank)),
          kTrain + " --data " + dataset() + " --freq low --out " + out.string() + kTiny +
              " --threads 1 --dist-timeout " + std::to_string(timeout_s),
          tag);
    const int rc = wait_rc(tag, 4 * timeout_s + 10);
    const std::string log = slurp(tag.string() + ".log");
    EXPECT_EQ(rc, 1) << log;
    // Timed by the rank itself, from the start of the rendezvous: loading
    // LibTorch on a busy machine must not count against it.
    const size_t at = log.find("gave up after ");
    ASSERT_NE(at, std::string::npos) << log;
    const double waited = std::stod(log.substr(at + 14));
    // The TCPStore client gives up when its next retry would pass the
    // deadline, up to a second early.
    EXPECT_GT(waited, timeout_s - 1.5) << log;
    EXPECT_LT(waited, timeout_s + 1) << log;
    EXPECT_NE(log.find("within 6 s (--dist-timeout; gave up after"), std::string::npos) << log;
    EXPECT_EQ(log.find("InitGoogleLogging"), std::string::npos) << log;
    EXPECT_EQ(log.find("socket.cpp"), std::string::npos) << log;
  }
}

TEST(TrainCli, RanksWithDifferentConfigurationsRefuseToTrain) {
  const fs::path out = dir() / "mismatch";
  const int port = port_for(4);
  start(rank_env(1, 2, port),
        kTrain + " --data " + dataset() + " --freq mid --out " + out.string() + kDistTiny + " --set model.width=8",
        dir() / "mismatch_r1");
  const auto r0 =
      run(rank_env(0, 2, port) + kTrain + " --data " + dataset() + " --freq mid --out " + out.string() + kDistTiny);
  EXPECT_NE(r0.code, 0);
  EXPECT_NE(wait_rc(dir() / "mismatch_r1", 60), 0);
  const std::string log1 = slurp(dir() / "mismatch_r1.log");
  EXPECT_NE(log1.find("rank 1: the configuration or the dataset differs from rank 0's"), std::string::npos) << log1;
  EXPECT_FALSE(fs::exists(out / "snapshots" / "epoch_0002.pt"));
}
