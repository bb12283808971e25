// The fault suite (docs/reliability.md): hostile inputs for every reader,
// same-path outputs, full disks, interrupted runs and concurrent writers,
// through the four tools as a user runs them. Every case must end in exit 0,
// or in exit 1 with our one-line message; never a crash (a signal, an abort,
// std::terminate), a LibTorch backtrace, a temporary file left behind, a
// partial or changed file under the output's name, or a changed input.
// Cases that must be refused also count as accepted-bad-input when they exit
// 0. The last test prints the tally and, with HSURE_FAULTS_SUMMARY=FILE,
// writes it as JSON; HSURE_FAULTS_LONG=1 runs every reader mutation through
// every tool instead of a sample (scripts/faults.sh).
#include <gtest/gtest.h>

#include <H5Cpp.h>
#include <sys/mount.h>
#include <unistd.h>
#include "run_command.h"
#include "scratch_dir.h"

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <regex>
#include <thread>

namespace fs = std::filesystem;

namespace {
using hsure::test::CommandResult;
CommandResult run(const std::string& args) { return hsure::test::run_command(args); }

const std::string kData = HSURE_DATA_EXE, kTrain = HSURE_TRAIN_EXE, kInfer = HSURE_INFER_EXE, kEval = HSURE_EVAL_EXE;
const std::string kRig = HSURE_SOURCE_DIR "/configs/rigs/cpu-128.yaml";
const std::string kScenes = HSURE_SOURCE_DIR "/configs/scenes/demo.yaml";
const fs::path kDir = hsure::test::scratch_dir("hsure_faults");
bool long_mode() { return std::getenv("HSURE_FAULTS_LONG") && std::string(std::getenv("HSURE_FAULTS_LONG")) == "1"; }

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

fs::path dir(const std::string& name) {
  const fs::path d = kDir / name;
  fs::create_directories(d);
  return d;
}

std::uint64_t digest(const fs::path& p) {
  std::uint64_t h = 1469598103934665603ULL;
  auto add = [&](const fs::path& f) {
    std::ifstream in(f, std::ios::binary);
    for (char c; in.get(c);) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ULL;
    for (char c : f.string()) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ULL;
  };
  if (fs::is_directory(p)) {
    std::vector<fs::path> files;
    for (const auto& e : fs::recursive_directory_iterator(p))
      if (e.is_regular_file()) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) add(f);
  } else if (fs::exists(p)) {
    add(p);
  } else {
    return 0;
  }
  return h;
}

bool has_temporary_files(const fs::path& d) {
  if (!fs::is_directory(d)) return false;
  for (const auto& e : fs::recursive_directory_iterator(d)) {
    const std::string n = e.path().filename().string();
    if (n.find(".tmp") != std::string::npos || n.find(".partial") != std::string::npos) return true;
  }
  return false;
}

struct Tally {
  int cases = 0, crashes = 0, backtraces = 0, partial = 0, harmed = 0, accepted_bad = 0, unreadable = 0;
  nlohmann::json problems = nlohmann::json::array();
};
Tally& tally() {
  static Tally t;
  return t;
}

enum class Expect { Refused, Either };

struct Case {
  Case(std::string name_, std::string command_, std::vector<fs::path> inputs_ = {}, fs::path output_ = {},
       Expect expect_ = Expect::Refused, std::string message_ = {})
      : name(std::move(name_)),
        command(std::move(command_)),
        inputs(std::move(inputs_)),
        output(std::move(output_)),
        expect(expect_),
        message(std::move(message_)) {}
  std::string name, command;
  std::vector<fs::path> inputs;  // must be unchanged afterwards
  fs::path output;               // a file or folder; on failure absent, or unchanged if it existed
  Expect expect;
  std::string message;  // a part of the refusal, when given
};

// Runs one case and checks every guarantee; returns the command's result.
CommandResult check_case(const Case& c) {
  std::vector<std::uint64_t> before;
  for (const auto& p : c.inputs) before.push_back(digest(p));
  const bool existed = !c.output.empty() && fs::exists(c.output);
  const std::uint64_t out_before = c.output.empty() ? 0 : digest(c.output);
  const CommandResult r = run(c.command);
  Tally& t = tally();
  ++t.cases;
  auto problem = [&](const std::string& what) {
    t.problems.push_back({{"case", c.name}, {"problem", what}, {"exit", r.code}, {"output", r.output.substr(0, 600)}});
    ADD_FAILURE() << c.name << ": " << what << " (exit " << r.code << ")\n" << c.command << "\n" << r.output;
  };
  const bool crashed = r.code >= 128 || r.output.find("terminate called") != std::string::npos ||
                       r.output.find("Segmentation fault") != std::string::npos ||
                       r.output.find("core dumped") != std::string::npos;
  if (crashed) ++t.crashes, problem("crash");
  if (r.output.find("Exception raised from") != std::string::npos || r.output.find("frame #") != std::string::npos)
    ++t.backtraces, problem("backtrace in the output");
  for (std::size_t i = 0; i < c.inputs.size(); ++i)
    if (digest(c.inputs[i]) != before[i]) ++t.harmed, problem("input changed: " + c.inputs[i].string());
  if (!c.output.empty()) {
    const fs::path parent = fs::is_directory(c.output) ? c.output : c.output.parent_path();
    if (has_temporary_files(parent)) ++t.partial, problem("temporary file left in " + parent.string());
    if (r.code != 0 && !fs::is_directory(c.output) && (existed ? digest(c.output) != out_before : fs::exists(c.output)))
      ++t.partial, problem("failed, but '" + c.output.string() + "' was written");
  }
  if (!crashed && r.code != 0) {
    const bool ours = r.code == 1 && r.output.find("[error]") != std::string::npos;
    // CLI11 refuses malformed flags itself (exit codes 100-120) with its own one-line message.
    const bool cli11 = r.code >= 100 && r.code < 128;
    if (!ours && !cli11) ++t.unreadable, problem("no readable error message");
    if (!c.message.empty() && r.output.find(c.message) == std::string::npos)
      problem("the message does not say '" + c.message + "'");
  }
  if (c.expect == Expect::Refused && r.code == 0) ++t.accepted_bad, problem("bad input accepted with exit 0");
  return r;
}

// --- shared, valid inputs -------------------------------------------------

const fs::path& dataset() {
  static const fs::path p = [] {
    const fs::path ds = dir("base") / "ds.h5";
    const auto r = run(kData + " simulate --quiet --rig " + kRig + " --scenes " + kScenes +
                       " --scene-set count=12 --dump-frames " + q(dir("base") / "frames") + " --out " + q(ds));
    EXPECT_EQ(r.code, 0) << r.output;
    return ds;
  }();
  return p;
}

const fs::path& ftp_prediction() {
  static const fs::path p = [] {
    const fs::path out = dir("base") / "ftp.h5";
    const auto r = run(kInfer + " ftp --data " + q(dataset()) + " --split all --out " + q(out));
    EXPECT_EQ(r.code, 0) << r.output;
    return out;
  }();
  return p;
}

const std::string kTiny = " --config " HSURE_SOURCE_DIR
                          "/configs/cpu-demo.yaml --set model.width=4 --set model.depth=2 "
                          "--set schedule.T_0=2 --set 'train.snapshots=[2]' --set train.epochs=2 --quiet --threads 1";

// One tiny run per frequency, for measure and --resume.
const std::vector<fs::path>& runs() {
  static const std::vector<fs::path> r = [] {
    std::vector<fs::path> out;
    for (const char* f : {"high", "mid", "low"}) {
      const fs::path d = dir("base") / (std::string("run-") + f);
      const auto t = run(kTrain + " --data " + q(dataset()) + " --freq " + f + " --out " + q(d) + kTiny);
      EXPECT_EQ(t.code, 0) << t.output;
      out.push_back(d);
    }
    return out;
  }();
  return r;
}
std::string run_flags() {
  std::string s;
  for (const auto& r : runs()) s += " --run " + q(r);
  return s;
}

// --- HDF5 mutations ---------------------------------------------------------

// Replaces dataset `name` of a copy of `src` by one of another shape or type.
enum class Mutation { Missing, Scalar, OneD, Longer, Smaller, OtherType };
const char* mutation_name(Mutation m) {
  switch (m) {
    case Mutation::Missing:
      return "missing";
    case Mutation::Scalar:
      return "scalar";
    case Mutation::OneD:
      return "1-D";
    case Mutation::Longer:
      return "longer";
    case Mutation::Smaller:
      return "smaller";
    case Mutation::OtherType:
      return "other-type";
  }
  return "?";
}

fs::path mutate(const fs::path& src, const std::string& name, Mutation m, const fs::path& out) {
  fs::copy_file(src, out, fs::copy_options::overwrite_existing);
  H5::Exception::dontPrint();
  H5::H5File f(out.string(), H5F_ACC_RDWR);
  std::vector<hsize_t> dims;
  H5T_class_t cls;
  {
    const H5::DataSet ds = f.openDataSet(name);
    cls = ds.getTypeClass();
    const H5::DataSpace s = ds.getSpace();
    dims.resize(static_cast<std::size_t>(s.getSimpleExtentNdims()));
    s.getSimpleExtentDims(dims.data());
  }
  f.unlink(name);
  if (m == Mutation::Missing) return out;
  // The replacement is of another shape (numbers stay numbers, strings
  // strings), or of the same shape and the other kind of value.
  const bool as_string = m == Mutation::OtherType ? cls != H5T_STRING : cls == H5T_STRING;
  auto create = [&](const H5::DataSpace& space) {
    if (as_string)
      f.createDataSet(name, H5::StrType(H5::PredType::C_S1, H5T_VARIABLE), space);
    else
      f.createDataSet(name, H5::PredType::NATIVE_INT32, space);
  };
  if (m == Mutation::Scalar) {
    create(H5::DataSpace(H5S_SCALAR));
    return out;
  }
  if (m == Mutation::OneD) dims = {7};
  if (m == Mutation::Longer) dims[0] *= 4;
  if (m == Mutation::Smaller) {
    if (dims.size() >= 3) {
      dims[dims.size() - 1] = std::max<hsize_t>(1, dims.back() / 2);
      dims[dims.size() - 2] = std::max<hsize_t>(1, dims[dims.size() - 2] / 2);
    } else {
      dims[0] = std::max<hsize_t>(1, dims[0] / 2);
    }
  }
  create(H5::DataSpace(static_cast<int>(dims.size()), dims.data()));
  return out;
}

void truncate_file(const fs::path& p, double fraction) {
  fs::resize_file(p, static_cast<std::uintmax_t>(fs::file_size(p) * fraction));
}

void truncate_copy(const fs::path& src, const fs::path& out, double fraction) {
  fs::copy_file(src, out, fs::copy_options::overwrite_existing);
  truncate_file(out, fraction);
}

}  // namespace

TEST(Faults, HostileDatasetsAreRefusedByEveryReader) {
  const fs::path d = dir("datasets");
  const std::vector<std::string> names = {
      "/hfcf",  "/mask", "/n_star",     "/d_star",      "/modulation",      "/phase_psp",      "/height_psp_mm",
      "/split", "/seed", "/scene_json", "/truth/phase", "/truth/height_mm", "/truth/object_id"};
  const std::vector<Mutation> mutations = {Mutation::Missing, Mutation::Scalar,  Mutation::OneD,
                                           Mutation::Longer,  Mutation::Smaller, Mutation::OtherType};
  int k = 0;
  for (const auto& name : names)
    for (const Mutation m : mutations) {
      const std::string tag = name.substr(1) + "-" + mutation_name(m);
      fs::path bad = d / (std::regex_replace(tag, std::regex("/"), "_") + ".h5");
      mutate(dataset(), name, m, bad);
      const std::string what = name + " " + mutation_name(m);
      check_case({"inspect: " + what, kData + " inspect " + q(bad), {bad}, {}});
      // A sample through the LibTorch tools (every case in the long mode).
      if (long_mode() || k++ % 7 == 0) {
        check_case({"ftp: " + what,
                    kInfer + " ftp --data " + q(bad) + " --split all --out " + q(d / "p.h5"),
                    {bad},
                    d / "p.h5"});
        check_case({"train: " + what,
                    kTrain + " --data " + q(bad) + " --freq high --out " + q(d / "run") + kTiny,
                    {bad},
                    d / "run" / "checkpoints" / "last.pt"});
      }
    }
  // The hostile shapes of the issue that first showed the faults.
  const fs::path longer = mutate(dataset(), "/split", Mutation::Longer, d / "split40.h5");
  check_case({"measure: /split longer than /hfcf",
              kInfer + " measure" + run_flags() + " --data " + q(longer) + " --out " + q(d / "m.h5"),
              {longer},
              d / "m.h5",
              Expect::Refused,
              "/split"});
  const fs::path smaller = mutate(dataset(), "/n_star", Mutation::Smaller, d / "small.h5");
  check_case({"eval: maps smaller than /hfcf",
              kEval + " --data " + q(smaller) + " --pred " + q(ftp_prediction()),
              {smaller, ftp_prediction()},
              {},
              Expect::Refused,
              "inconsistent"});
  for (double fraction : {0.0, 0.01, 0.5, 0.99}) {
    const fs::path cut = d / ("cut" + std::to_string(static_cast<int>(fraction * 100)) + ".h5");
    truncate_copy(dataset(), cut, fraction);
    check_case({"inspect: truncated to " + std::to_string(fraction), kData + " inspect " + q(cut), {cut}, {}});
    check_case({"ftp: truncated to " + std::to_string(fraction),
                kInfer + " ftp --data " + q(cut) + " --out " + q(d / "p.h5"),
                {cut},
                d / "p.h5"});
  }
}

TEST(Faults, HostilePredictionsAreRefusedByEval) {
  const fs::path d = dir("predictions");
  const std::vector<std::string> names = {"/height_mm",    "/phase_abs", "/phase_wrapped", "/scene_index", "/mask_pred",
                                          "/fringe_order", "/xyz"};
  int k = 0;
  for (const auto& name : names)
    for (const Mutation m : {Mutation::Missing, Mutation::Scalar, Mutation::OneD, Mutation::Longer, Mutation::Smaller,
                             Mutation::OtherType}) {
      if (!long_mode() && k++ % 3 != 0) continue;
      const fs::path bad = d / (name.substr(1) + "-" + mutation_name(m) + ".h5");
      mutate(ftp_prediction(), name, m, bad);
      check_case({"eval: prediction " + name + " " + mutation_name(m),
                  kEval + " --data " + q(dataset()) + " --pred " + q(bad) + " --out " + q(d / "report"),
                  {bad, dataset()},
                  d / "report" / "report.json"});
    }
  // The JSON attribute with a key of the wrong type (found by the prediction
  // fuzzer, tests/fuzz): refused when the file is opened, naming the key.
  for (const auto& [key, value] :
       std::vector<std::pair<std::string, nlohmann::json>>{{"timings_s", {{"network", "fast"}}}, {"runs", 3}}) {
    const fs::path bad = d / ("attribute-" + key + ".h5");
    fs::copy_file(ftp_prediction(), bad, fs::copy_options::overwrite_existing);
    {
      H5::H5File f(bad.string(), H5F_ACC_RDWR);
      H5::Group root = f.openGroup("/");
      std::string text;
      {
        const H5::Attribute old = root.openAttribute("hsure_prediction");
        old.read(old.getStrType(), text);
      }
      nlohmann::json a = nlohmann::json::parse(text);
      a[key] = value;
      root.removeAttr("hsure_prediction");
      const H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
      root.createAttribute("hsure_prediction", type, H5::DataSpace(H5S_SCALAR)).write(type, a.dump());
    }
    check_case({"eval: prediction attribute " + key + " of the wrong type",
                kEval + " --data " + q(dataset()) + " --pred " + q(bad) + " --out " + q(d / "report"),
                {bad, dataset()},
                d / "report" / "report.json",
                Expect::Refused,
                "\"" + key + "\" must be"});
  }
  const fs::path cut = d / "cut.h5";
  truncate_copy(ftp_prediction(), cut, 0.5);
  check_case(
      {"eval: truncated prediction", kEval + " --data " + q(dataset()) + " --pred " + q(cut), {cut, dataset()}, {}});
  // The dataset path stored in a prediction, spelled another way, is the same dataset.
  const fs::path link = d / "ds-link.h5";
  fs::create_symlink(dataset(), link);
  check_case({"eval: the dataset through a link",
              kEval + " --data " + q(link) + " --pred " + q(ftp_prediction()),
              {dataset(), ftp_prediction()},
              {},
              Expect::Either});
  EXPECT_EQ(run(kEval + " --data " + q(link) + " --pred " + q(ftp_prediction())).code, 0);
}

TEST(Faults, CorruptConfigurationsImagesAndCheckpointsGiveOneMessage) {
  const fs::path d = dir("corrupt");
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(d / name, std::ios::binary) << text;
    return d / name;
  };
  const std::vector<std::pair<std::string, std::string>> texts = {
      {"empty", ""},
      {"binary", std::string("\x89PNG\r\n\x1a\n\0\0\xff\xfe", 12)},  // 12 bytes, two of them NUL
      {"list", "- 1\n- 2\n"},
      {"unclosed", "projector: {width: 160\n"},
      {"tabs", "projector:\n\twidth: 160\n"},
      {"scalar", "42\n"}};
  for (const auto& [tag, text] : texts) {
    const fs::path f = write(tag + ".yaml", text);
    check_case({"simulate --rig " + tag,
                kData + " simulate --quiet --rig " + q(f) + " --scenes " + kScenes + " --out " + q(d / "x.h5"),
                {f},
                d / "x.h5"});
    check_case({"simulate --scenes " + tag,
                kData + " simulate --quiet --rig " + kRig + " --scenes " + q(f) + " --out " + q(d / "x.h5"),
                {f},
                d / "x.h5"});
    check_case({"train --config " + tag,
                kTrain + " --config " + q(f) + " --data " + q(dataset()) + " --freq high --out " +
                    q(d / ("run-" + tag)) + " --quiet",
                {f, dataset()},
                d / ("run-" + tag) / "checkpoints" / "last.pt"});
    check_case({"import --manifest " + tag,
                kData + " import --quiet --manifest " + q(f) + " --out " + q(d / "x.h5"),
                {f},
                d / "x.h5"});
    check_case(
        {"reconstruct --calib " + tag,
         kInfer + " reconstruct --phase " + q(dataset()) + ":/phase_psp --calib " + q(f) + " --out " + q(d / "rec"),
         {f, dataset()},
         {}});
  }
  // Images: corrupt and truncated PNG and TIFF frames of an import, and a phase map.
  const fs::path frames = dataset().parent_path() / "frames";
  const fs::path copy = d / "frames";
  fs::remove_all(copy);
  fs::copy(frames, copy, fs::copy_options::recursive);
  const fs::path hfcf = copy / "scene_00000" / "hfcf.png";
  ASSERT_TRUE(fs::exists(hfcf)) << "the dumped frames moved: update the fault suite";
  truncate_file(hfcf, 0.5);
  check_case({"import: a truncated PNG",
              kData + " import --quiet --manifest " + q(copy / "manifest.yaml") + " --out " + q(d / "imp.h5"),
              {copy},
              d / "imp.h5"});
  std::ofstream(hfcf, std::ios::binary) << "not an image";
  check_case({"import: a text file named .png",
              kData + " import --quiet --manifest " + q(copy / "manifest.yaml") + " --out " + q(d / "imp.h5"),
              {copy},
              d / "imp.h5"});
  const fs::path tiff = write("phase.tiff", "II*\0garbage");
  check_case({"reconstruct: a corrupt TIFF",
              kInfer + " reconstruct --phase " + q(tiff) + " --calib " + q(frames / "calibration.yaml") + " --out " +
                  q(d / "rec"),
              {tiff},
              d / "rec" / "points.ply"});
  // Checkpoints and snapshots: truncated, empty and foreign .pt files.
  const fs::path run = d / "run";
  fs::remove_all(run);
  fs::copy(runs()[0], run, fs::copy_options::recursive);
  const fs::path last = run / "checkpoints" / "last.pt";
  truncate_file(last, 0.5);
  check_case({"train --resume: a truncated last.pt",
              kTrain + " --data " + q(dataset()) + " --freq high --out " + q(run) + " --resume --quiet --threads 1",
              {dataset()},
              {},
              Expect::Refused,
              "cannot resume"});
  std::ofstream(last, std::ios::binary) << "";
  check_case({"train --resume: an empty last.pt",
              kTrain + " --data " + q(dataset()) + " --freq high --out " + q(run) + " --resume --quiet --threads 1",
              {dataset()},
              {},
              Expect::Refused,
              "cannot resume"});
  const fs::path snap = run / "snapshots" / "epoch_0002.pt";
  truncate_file(snap, 0.3);
  check_case({"measure: a truncated snapshot",
              kInfer + " measure --run " + q(run) + " --run " + q(runs()[1]) + " --run " + q(runs()[2]) + " --data " +
                  q(dataset()) + " --out " + q(d / "m.h5"),
              {dataset(), run},
              d / "m.h5",
              Expect::Refused,
              "snapshot"});
}

TEST(Faults, AnOutputThatNamesAnInputIsRefusedBeforeAnythingIsWritten) {
  const fs::path d = dir("same_path");
  const fs::path ds = d / "ds.h5";
  fs::copy_file(dataset(), ds, fs::copy_options::overwrite_existing);
  const std::string cd = "cd " + q(d) + " && ";
  for (const std::string& spelling : {ds.string(), std::string("./ds.h5"), (d / "." / "ds.h5").string()}) {
    check_case({"ftp --out " + spelling,
                cd + kInfer + " ftp --data ds.h5 --out " + spelling,
                {ds},
                ds,
                Expect::Refused,
                "is the input"});
    check_case({"measure --out " + spelling,
                cd + kInfer + " measure" + run_flags() + " --data ds.h5 --out " + spelling,
                {ds},
                ds,
                Expect::Refused,
                "is the input"});
  }
  fs::create_symlink(ds, d / "link.h5");
  check_case({"ftp --out a link to the input",
              cd + kInfer + " ftp --data ds.h5 --out link.h5",
              {ds},
              ds,
              Expect::Refused,
              "is the input"});
  const fs::path snapshot = runs()[0] / "snapshots" / "epoch_0002.pt";
  check_case({"measure --out a snapshot of its run",
              kInfer + " measure" + run_flags() + " --data " + q(ds) + " --out " + q(snapshot),
              {runs()[0]},
              snapshot,
              Expect::Refused,
              "is the input"});
  const fs::path rig = d / "rig.yaml";
  fs::copy_file(kRig, rig, fs::copy_options::overwrite_existing);
  check_case({"simulate --out the rig",
              kData + " simulate --quiet --rig " + q(rig) + " --scenes " + kScenes + " --out " + q(rig),
              {rig},
              rig,
              Expect::Refused,
              "is the input"});
  const fs::path frames = d / "frames";
  fs::remove_all(frames);
  fs::copy(dataset().parent_path() / "frames", frames, fs::copy_options::recursive);
  check_case(
      {"import --out the manifest",
       kData + " import --quiet --manifest " + q(frames / "manifest.yaml") + " --out " + q(frames / "manifest.yaml"),
       {frames},
       frames / "manifest.yaml",
       Expect::Refused,
       "is the input"});
  check_case({"import --out a frame",
              kData + " import --quiet --manifest " + q(frames / "manifest.yaml") + " --out " +
                  q(frames / "scene_00000" / "hfcf.png"),
              {frames},
              frames / "scene_00000" / "hfcf.png",
              Expect::Refused,
              "is the input"});
  // Shards, merged into one of themselves under another spelling.
  for (int i = 0; i < 2; ++i)
    ASSERT_EQ(run(kData + " simulate --quiet --rig " + kRig + " --scenes " + kScenes + " --scene-set count=4 --shard " +
                  std::to_string(i) + "/2 --out " + q(d / ("s" + std::to_string(i) + ".h5")))
                  .code,
              0);
  check_case({"merge --out ./s0.h5",
              cd + kData + " merge --quiet s0.h5 s1.h5 --out ./s0.h5",
              {d / "s0.h5", d / "s1.h5"},
              d / "s0.h5",
              Expect::Refused,
              "is the input"});
  // reconstruct writing height_mm.tiff over its input phase.
  const fs::path rec = d / "rec";
  fs::create_directories(rec);
  fs::copy_file(fs::path(HSURE_SOURCE_DIR) / "configs" / "rigs" / "cpu-128.yaml", rec / "height_mm.tiff",
                fs::copy_options::overwrite_existing);
  check_case({"reconstruct over its input",
              kInfer + " reconstruct --phase " + q(rec / "height_mm.tiff") + " --calib " +
                  q(dataset().parent_path() / "frames" / "calibration.yaml") + " --out " + q(rec),
              {rec / "height_mm.tiff"},
              rec / "height_mm.tiff",
              Expect::Refused,
              "is the input"});
  // A finished run is continued with --resume, never overwritten by a new one.
  const fs::path done = d / "done";
  fs::remove_all(done);
  fs::copy(runs()[0], done, fs::copy_options::recursive);
  check_case({"train --out a finished run",
              kTrain + " --data " + q(dataset()) + " --freq high --out " + q(done) + kTiny,
              {done},
              {},
              Expect::Refused,
              "--resume"});
  check_case({"train --out the dataset",
              kTrain + " --data " + q(ds) + " --freq high --out " + q(ds) + kTiny,
              {ds},
              {},
              Expect::Refused,
              "is the input"});
}

TEST(Faults, BadValuesAreRefusedWithWhatToDo) {
  const fs::path d = dir("values");
  auto frames_copy = [&](const std::string& name) {
    const fs::path c = d / name;
    fs::remove_all(c);
    fs::copy(dataset().parent_path() / "frames", c, fs::copy_options::recursive);
    return c;
  };
  auto to_16bit = [](const fs::path& png) {
    cv::Mat m = cv::imread(png.string(), cv::IMREAD_UNCHANGED);
    m.convertTo(m, CV_16U, 257.0);
    cv::imwrite(png.string(), m);
  };
  // 16-bit captures with the 8-bit default full_scale, and mixed bit depths.
  const fs::path deep = frames_copy("deep");
  for (const auto& e : fs::recursive_directory_iterator(deep))
    if (e.path().extension() == ".png") to_16bit(e.path());
  check_case({"import: 16-bit frames, full_scale 255",
              kData + " import --quiet --manifest " + q(deep / "manifest.yaml") + " --out " + q(d / "x.h5"),
              {deep},
              d / "x.h5",
              Expect::Refused,
              "full_scale"});
  const fs::path mixed = frames_copy("mixed");
  to_16bit(mixed / "scene_00000" / "high_01.png");
  check_case({"import: mixed 8/16-bit frames",
              kData + " import --quiet --manifest " + q(mixed / "manifest.yaml") + " --out " + q(d / "x.h5"),
              {mixed},
              d / "x.h5",
              Expect::Refused,
              "bit depth"});
  // Manifest values and a calibration that disagrees with the rig.
  auto edit = [&](const fs::path& folder, const std::string& pattern, const std::string& replacement) {
    std::ifstream in(folder / "manifest.yaml");
    std::string text((std::istreambuf_iterator<char>(in)), {});
    in.close();
    std::ofstream(folder / "manifest.yaml") << std::regex_replace(text, std::regex(pattern), replacement);
  };
  const fs::path nan = frames_copy("nan");
  edit(nan, "amplitude_threshold: [^\\n]*", "amplitude_threshold: .nan");
  check_case({"import: amplitude_threshold .nan",
              kData + " import --quiet --manifest " + q(nan / "manifest.yaml") + " --out " + q(d / "x.h5"),
              {nan},
              d / "x.h5",
              Expect::Refused,
              "amplitude_threshold"});
  const fs::path zero = frames_copy("zero");
  edit(zero, "full_scale: [^\\n]*", "full_scale: 0");
  check_case({"import: full_scale 0",
              kData + " import --quiet --manifest " + q(zero / "manifest.yaml") + " --out " + q(d / "x.h5"),
              {zero},
              d / "x.h5",
              Expect::Refused,
              "full_scale"});
  const fs::path other = frames_copy("other_rig");
  {
    std::ifstream in(kRig);
    std::string text((std::istreambuf_iterator<char>(in)), {});
    std::ofstream(other / "rig16.yaml") << std::regex_replace(text, std::regex("fringe_counts: \\[32, 8, 1\\]"),
                                                              "fringe_counts: [16, 8, 1]");
    std::ofstream(other / "rig_cols.yaml") << std::regex_replace(text, std::regex("axis: rows"), "axis: cols");
  }
  edit(other, "rig: [^\\n]*", "rig: rig16.yaml");
  check_case({"import: calibration fringe_count 32, rig 16",
              kData + " import --quiet --manifest " + q(other / "manifest.yaml") + " --out " + q(d / "x.h5"),
              {other},
              d / "x.h5",
              Expect::Refused,
              "rig16.yaml"});
  check_case({"measure --frames: rig and calibration disagree",
              kInfer + " measure" + run_flags() + " --frames " + q(other / "scene_00000" / "hfcf.png") + " --rig " +
                  q(other / "rig16.yaml") + " --calib " + q(other / "calibration.yaml") + " --out " + q(d / "m.h5"),
              {other},
              d / "m.h5",
              Expect::Refused,
              "calibration.yaml"});
  check_case({"measure --frames: --full-scale 0",
              kInfer + " measure" + run_flags() + " --frames " + q(other / "scene_00000" / "hfcf.png") + " --rig " +
                  kRig + " --calib " + q(other / "calibration.yaml") + " --full-scale 0 --out " + q(d / "m.h5"),
              {other},
              d / "m.h5",
              Expect::Refused,
              "--full-scale"});
  check_case({"measure --frames: 16-bit frames, --full-scale 255",
              kInfer + " measure" + run_flags() + " --frames " + q(deep / "scene_00000" / "hfcf.png") + " --rig " +
                  kRig + " --calib " + q(deep / "calibration.yaml") + " --out " + q(d / "m.h5"),
              {deep},
              d / "m.h5",
              Expect::Refused,
              "--full-scale"});
  // Simulator values: NaN, negative, infinite, and sizes beyond memory or sense.
  const std::vector<std::pair<std::string, std::string>> sets = {
      {"--scene-set 'exposure_scale=[.nan, 1]'", "finite"},
      {"--scene-set 'exposure_scale=[-1, 1]'", "exposure_scale"},
      {"--scene-set max_texture_amplitude=.nan", "finite"},
      {"--set radiometry.full_well_e=.inf", "finite"},
      {"--set radiometry.exposure=.nan", "exposure"},
      {"--scene-set 'objects_per_scene=[1, 200000]'", "<= 254"},
      {"--set projector.width=2000000000", "at most 16384"},
      {"--set 'fringes.psp_steps=[200000, 6, 6]'", "at most 64"}};
  for (const auto& [set, message] : sets)
    check_case({"simulate " + set,
                kData + " simulate --quiet --rig " + kRig + " --scenes " + kScenes + " --scene-set count=2 " + set +
                    " --out " + q(d / "sim.h5"),
                {},
                d / "sim.h5",
                Expect::Refused,
                message});
  // A recalibration with a negative variance scale, one from before variance maps, and a run's network
  // changed on --resume.
  const fs::path run = d / "run";
  fs::remove_all(run);
  fs::copy(runs()[0], run, fs::copy_options::recursive);
  const auto refused_recalibration = [&](const std::string& name, const std::string& text, const std::string& message) {
    std::ofstream(run / "recalibration.json") << text << "\n";
    check_case({"measure: " + name,
                kInfer + " measure --run " + q(run) + " --run " + q(runs()[1]) + " --run " + q(runs()[2]) + " --data " +
                    q(dataset()) + " --out " + q(d / "m.h5"),
                {run},
                d / "m.h5",
                Expect::Refused,
                message});
  };
  refused_recalibration("negative variance scale", R"({"variance_map": {"s2_phi": [0.001], "scale": [-2]}})",
                        "scales must be positive");
  refused_recalibration("recalibration without a variance map", R"({"variance_scale": 2})", "has no variance_map");
  fs::remove(run / "recalibration.json");
  check_case({"train --resume --set model.width=8",
              kTrain + " --data " + q(dataset()) + " --freq high --out " + q(run) +
                  " --resume --quiet --threads 1 --set model.width=8 --set train.epochs=3",
              {},
              {},
              Expect::Refused,
              "model.width"});
}

TEST(Faults, AFullDiskFailsLoudlyAndLeavesNothingBehind) {
  const fs::path disk = dir("disk");
  if (::geteuid() != 0 || ::mount("tmpfs", disk.c_str(), "tmpfs", 0, "size=600k") != 0)
    GTEST_SKIP() << "the disk-full cases need root and tmpfs (mount failed): skipped";
  struct Unmount {
    fs::path p;
    ~Unmount() { ::umount(p.c_str()); }
  } unmount{disk};
  const std::vector<Case> cases = {
      {"simulate onto a full disk",
       kData + " simulate --quiet --rig " + kRig + " --scenes " + kScenes + " --scene-set count=12 --out " +
           q(disk / "ds.h5"),
       {},
       disk / "ds.h5"},
      {"ftp onto a full disk",
       kInfer + " ftp --data " + q(dataset()) + " --split all --out " + q(disk / "p.h5"),
       {dataset()},
       disk / "p.h5"},
      {"measure onto a full disk",
       kInfer + " measure" + run_flags() + " --data " + q(dataset()) + " --split all --out " + q(disk / "m.h5"),
       {dataset()},
       disk / "m.h5"},
      {"measure --maps onto a full disk",
       kInfer + " measure" + run_flags() + " --data " + q(dataset()) + " --maps 12 --split all --out " +
           q(disk / "m.h5"),
       {dataset()},
       disk / "m.h5"},
      {"merge onto a full disk",
       kData + " merge --quiet " + q(dir("same_path") / "s0.h5") + " " + q(dir("same_path") / "s1.h5") + " --out " +
           q(disk / "merged.h5"),
       {},
       disk / "merged.h5",
       Expect::Either},
      {"train onto a full disk",
       kTrain + " --data " + q(dataset()) + " --freq high --out " + q(disk / "run") +
           " --config " HSURE_SOURCE_DIR "/configs/cpu-demo.yaml --set train.epochs=3 --quiet --threads 1",
       {dataset()},
       disk / "run" / "checkpoints" / "best.pt"},
  };
  for (const Case& c : cases) {
    const CommandResult r = check_case(c);
    if (r.code != 0) {
      EXPECT_EQ(r.output.find("] [info] wrote"), std::string::npos) << c.name << ": a success line\n" << r.output;
      EXPECT_EQ(r.output.find("frames ->"), std::string::npos) << c.name << ": a success line\n" << r.output;
    }
    EXPECT_FALSE(has_temporary_files(disk)) << c.name;
    for (const auto& e : fs::directory_iterator(disk)) fs::remove_all(e.path());
  }
}

TEST(Faults, ConcurrentWritersAndInterruptedRecords) {
  const fs::path d = dir("concurrent");
  // Two writers of one prediction: both finish, and the file is one of theirs, whole.
  const std::string ftp = kInfer + " ftp --data " + q(dataset()) + " --split all --out " + q(d / "p.h5");
  std::thread a([&] { EXPECT_EQ(run(ftp).code, 0); });
  const CommandResult b = run(ftp);
  a.join();
  EXPECT_EQ(b.code, 0) << b.output;
  EXPECT_EQ(run(kEval + " --data " + q(dataset()) + " --pred " + q(d / "p.h5")).code, 0);
  EXPECT_FALSE(has_temporary_files(d));
  // Two trainers of one run directory: the second is turned away at once.
  const fs::path out = d / "run";
  const std::string train = kTrain + " --data " + q(dataset()) + " --freq high --out " + q(out) +
                            " --config " HSURE_SOURCE_DIR
                            "/configs/cpu-demo.yaml --set model.width=4 "
                            "--set model.depth=2 --set train.epochs=400 --quiet --threads 1";
  const fs::path pid = d / "first.pid";
  std::system(("(" + train + " > " + q(d / "first.log") + " 2>&1 & echo $! > " + q(pid) + ")").c_str());
  for (int i = 0; i < 1200 && !fs::exists(out / "checkpoints" / "last.pt"); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_TRUE(fs::exists(out / "checkpoints" / "last.pt"));
  const std::string resume =
      kTrain + " --data " + q(dataset()) + " --freq high --out " + q(out) + " --resume --quiet --threads 1";
  check_case({"a second trainer on a run in progress", resume, {}, {}, Expect::Refused, "in use by another process"});
  int first_pid = 0;
  std::ifstream(pid) >> first_pid;
  std::system(("kill -9 " + std::to_string(first_pid)).c_str());
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  // A record logged after the last checkpoint (a kill between the two) is
  // not repeated on --resume: the epochs in metrics.jsonl stay 1, 2, 3, ...
  const int epochs_run = nlohmann::json::parse(std::ifstream(out / "run.json"))["epochs_run"].get<int>();
  std::ofstream(out / "metrics.jsonl", std::ios::app) << "{\"epoch\": 99999, \"loss\": 1}\n{\"epo";
  const std::string epochs = std::to_string(epochs_run + 2);
  const CommandResult resumed =
      run(resume + " --set train.epochs=" + epochs + " --set 'train.snapshots=[" + epochs + "]'");
  ASSERT_EQ(resumed.code, 0) << resumed.output;
  std::ifstream in(out / "metrics.jsonl");
  int expected = 1;
  for (std::string line; std::getline(in, line); ++expected)
    EXPECT_EQ(nlohmann::json::parse(line)["epoch"].get<int>(), expected) << line;
  EXPECT_EQ(expected, epochs_run + 3);
}

TEST(Faults, ZzSummary) {
  const Tally& t = tally();
  const nlohmann::json j = {{"cases", t.cases},
                            {"crashes", t.crashes},
                            {"backtraces", t.backtraces},
                            {"partial_outputs", t.partial},
                            {"harmed_inputs", t.harmed},
                            {"accepted_bad_inputs", t.accepted_bad},
                            {"unreadable_errors", t.unreadable},
                            {"long_mode", long_mode()},
                            {"problems", t.problems}};
  std::printf(
      "fault suite: %d cases, %d crashes, %d backtraces, %d partial outputs, %d harmed inputs, %d bad inputs "
      "accepted, %d unreadable errors\n",
      t.cases, t.crashes, t.backtraces, t.partial, t.harmed, t.accepted_bad, t.unreadable);
  if (const char* p = std::getenv("HSURE_FAULTS_SUMMARY")) std::ofstream(p) << j.dump(2) << "\n";
  // ctest runs each test in a process of its own: the tally is that of a
  // whole run of this binary (scripts/faults.sh); each case failed its own
  // test already.
  if (t.cases == 0) GTEST_SKIP() << "no cases in this process: run the whole binary for the tally";
  EXPECT_EQ(t.crashes + t.backtraces + t.partial + t.harmed + t.accepted_bad + t.unreadable, 0);
}
