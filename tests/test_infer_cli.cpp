// Simulate, train tiny networks, infer, evaluate: the whole chain through the executables.
#include <gtest/gtest.h>

#include <unistd.h>
#include "infer/prediction.h"
#include "infer/recalibration.h"
#include "run_command.h"
#include "scratch_dir.h"

#include <yaml-cpp/yaml.h>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

namespace fs = std::filesystem;
using namespace hsure;

namespace {
using test::CommandResult;
CommandResult run(const std::string& args) { return test::run_command(args); }

const fs::path kDir = hsure::test::scratch_dir("hsure_infer_cli");

// True when two prediction files hold the same values (NaN equal to NaN) in
// the space-separated datasets.
bool same_datasets(const std::string& a, const std::string& b, const std::string& datasets) {
  return std::system(
             (HSURE_PYTHON " " HSURE_SOURCE_DIR "/tests/reference/h5_equal.py " + a + " " + b + " '" + datasets + "'")
                 .c_str()) == 0;
}

const std::string kData = HSURE_DATA_EXE, kTrain = HSURE_TRAIN_EXE, kInfer = HSURE_INFER_EXE, kEval = HSURE_EVAL_EXE;
}  // namespace

TEST(InferCli, InferThenEvaluateATinyTrainedModel) {
  fs::remove_all(kDir);
  fs::create_directories(kDir);
  const std::string ds = (kDir / "ds.h5").string();
  auto r = run(kData +
               " simulate --quiet --rig " HSURE_SOURCE_DIR "/configs/rigs/cpu-128.yaml --scenes " HSURE_SOURCE_DIR
               "/configs/scenes/demo.yaml --scene-set count=20 --out " +
               ds + " --dump-frames " + (kDir / "frames").string());
  ASSERT_EQ(r.code, 0) << r.output;
  // Tiny runs of the three frequencies under kDir/<prefix>-<freq>: their --run flags, "" after a failure.
  const auto train_tiny = [&](const std::string& prefix, const std::string& settings) {
    std::string flags;
    for (const char* f : {"high", "mid", "low"}) {
      const std::string out = (kDir / (prefix + "-" + f)).string();
      const auto t =
          run(kTrain + " --data " + ds + " --freq " + f + " --out " + out +
              " --config " HSURE_SOURCE_DIR "/configs/cpu-demo.yaml --set model.width=4 --set model.depth=2 " +
              settings + " --quiet");
      if (t.code != 0) {
        ADD_FAILURE() << t.output;
        return std::string();
      }
      flags += " --run " + out;
    }
    return flags;
  };
  const std::string runs =
      train_tiny("run", "--set train.epochs=2 --set schedule.T_0=1 --set 'train.snapshots=[1, 2]'");
  ASSERT_FALSE(runs.empty());
  const std::string pred = (kDir / "ens.h5").string(), single = (kDir / "single.h5").string(),
                    mc = (kDir / "mc.h5").string(), ftp = (kDir / "ftp.h5").string();
  r = run(kInfer + " measure" + runs + " --data " + ds + " --out " + pred + " --maps 1");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("network"), std::string::npos);  // per-stage timings
  ASSERT_EQ(run(kInfer + " measure" + runs + " --data " + ds + " --out " + single + " --snapshots last").code, 0);
  // only:K picks one snapshot: the second of two is the last one; the first differs.
  const std::string only2 = (kDir / "only2.h5").string(), only1 = (kDir / "only1.h5").string();
  ASSERT_EQ(run(kInfer + " measure" + runs + " --data " + ds + " --out " + only2 + " --snapshots only:2").code, 0);
  ASSERT_EQ(run(kInfer + " measure" + runs + " --data " + ds + " --out " + only1 + " --snapshots only:1").code, 0);
  EXPECT_TRUE(same_datasets(single, only2, "mu_n phase_abs height_mm"));
  EXPECT_FALSE(same_datasets(single, only1, "mu_n"));
  for (const char* bad : {"only:3", "only:x", "only:0", "2x"})
    EXPECT_NE(run(kInfer + " measure" + runs + " --data " + ds + " --out " + (kDir / "bad.h5").string() +
                  " --snapshots " + bad)
                  .code,
              0)
        << bad;
  ASSERT_EQ(run(kInfer + " measure" + runs + " --data " + ds + " --out " + mc + " --mc-dropout 3").code, 0);
  {
    // The masks are seeded: the same command gives the same file, another seed other masks.
    const std::string again = (kDir / "mc-again.h5").string(), other = (kDir / "mc-other.h5").string();
    ASSERT_EQ(run(kInfer + " measure" + runs + " --data " + ds + " --out " + again + " --mc-dropout 3").code, 0);
    ASSERT_EQ(
        run(kInfer + " measure" + runs + " --data " + ds + " --out " + other + " --mc-dropout 3 --mc-seed 7").code, 0);
    EXPECT_TRUE(same_datasets(mc, again, "mu_n mu_d s2_model_n s2_data_n phase_abs height_mm"));
    EXPECT_FALSE(same_datasets(mc, other, "s2_model_n"));
    EXPECT_EQ(infer::PredictionReader(other).attributes().value("mc_seed", -1), 7);
  }
  {
    // Networks trained without dropout have nothing for MC dropout to sample.
    const std::string plain =
        train_tiny("plain", "--set model.dropout=0 --set train.epochs=1 --set 'train.snapshots=[1]'");
    ASSERT_FALSE(plain.empty());
    r = run(kInfer + " measure" + plain + " --data " + ds + " --out " + (kDir / "plain-mc.h5").string() +
            " --mc-dropout 3");
    EXPECT_NE(r.code, 0);
    EXPECT_NE(r.output.find("trained with dropout"), std::string::npos) << r.output;
    EXPECT_FALSE(fs::exists(kDir / "plain-mc.h5"));
  }
  ASSERT_EQ(run(kInfer + " ftp --data " + ds + " --out " + ftp).code, 0);
  bool png = false, ply = false;
  for (const auto& e : fs::recursive_directory_iterator(kDir / "ens_frames")) {
    png |= e.path().filename() == "s_phi_high.png";
    ply |= e.path().filename() == "points.ply";
  }
  EXPECT_TRUE(png && ply);

  const std::string report = (kDir / "report").string();
  r = run(kEval + " --data " + ds + " --pred ensemble=" + pred + " --pred single=" + single + " --pred mc=" + mc +
          " --pred ftp=" + ftp + " --out " + report);
  ASSERT_EQ(r.code, 0) << r.output;
  const auto j = nlohmann::json::parse(std::ifstream(report + "/report.json"));
  ASSERT_EQ(j["methods"].size(), 4u);
  for (const auto& m : j["methods"]) {
    EXPECT_EQ(m["frames"], 2);  // the test split of 20 scenes
    EXPECT_TRUE(m["height_mae_mm"].is_number()) << m["name"];
    EXPECT_EQ(m["frequencies"].size(), 3u);
  }
  EXPECT_TRUE(j["methods"][0]["frequencies"][0]["uncertainty"]["phi"]["spearman"].is_number());
  EXPECT_FALSE(j["methods"][3]["frequencies"][0].contains("uncertainty"));  // FTP has none
  // p_order_error is judged on the pixels whose order errors the report counts.
  for (int k : {0, 1, 2}) {
    const auto& o = j["methods"][k]["order_error_probability"];
    ASSERT_TRUE(o.is_object()) << j["methods"][k]["name"];
    EXPECT_GT(o["n"].get<double>(), 0);
    EXPECT_NEAR(o["events"].get<double>() / o["n"].get<double>(),
                j["methods"][k]["frequencies"][0]["fringe_order_error_rate"].get<double>(), 1e-12);
  }
  EXPECT_FALSE(j["methods"][3].contains("order_error_probability"));
  EXPECT_TRUE(j["label_floor"]["height_mae_mm"].is_number());
  EXPECT_TRUE(fs::exists(report + "/report.md"));

  // The bf16 fast path against the fp32 eager networks: the accuracy bound of docs/performance.md.
  const std::string eager = (kDir / "eager.h5").string(), bf16 = (kDir / "bf16.h5").string();
  ASSERT_EQ(run(kInfer + " measure" + runs + " --data " + ds + " --out " + eager + " --eager --precision fp32").code,
            0);
  ASSERT_EQ(run(kInfer + " measure" + runs + " --data " + ds + " --out " + bf16 + " --precision bf16").code, 0);
  EXPECT_EQ(
      std::system((HSURE_PYTHON " " HSURE_SOURCE_DIR "/tests/reference/bf16_bound.py " + ds + " " + eager + " " + bf16)
                      .c_str()),
      0);
  // The networks side by side (--lanes 2) and one after another (--lanes 1) write the same numbers.
  const std::string one_lane = (kDir / "lanes1.h5").string(), two_lanes = (kDir / "lanes2.h5").string();
  r = run(kInfer + " --threads 2 measure" + runs + " --data " + ds + " --out " + one_lane +
          " --precision bf16 --lanes 1");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("networks one after another"), std::string::npos) << r.output;
  r = run(kInfer + " --threads 2 measure" + runs + " --data " + ds + " --out " + two_lanes +
          " --precision bf16 --lanes 2");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(same_datasets(one_lane, two_lanes, "mu_n s2_phi phase_abs height_mm"));
  EXPECT_NE(run(kInfer + " measure" + runs + " --data " + ds + " --out " + two_lanes + " --lanes -1").code, 0);
  // --tune-lanes times both ways in the setup and keeps the faster: the same
  // numbers either way. The log gives the setup and the first frame's latency.
  const std::string tuned = (kDir / "tuned.h5").string();
  r = run(kInfer + " --threads 2 measure" + runs + " --data " + ds + " --out " + tuned +
          " --precision bf16 --tune-lanes");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("first frame after"), std::string::npos) << r.output;
  EXPECT_TRUE(same_datasets(one_lane, tuned, "mu_n s2_phi phase_abs height_mm"));

  // A captured frame (the sensor image of scene 0) measures exactly like its dataset row.
  const std::string all = (kDir / "all.h5").string(), cap = (kDir / "capture.h5").string();
  // One frame per network pass in both runs, so the convolutions see the same batch shape.
  ASSERT_EQ(run(kInfer + " measure" + runs + " --data " + ds + " --split all --batch 1 --out " + all).code, 0);
  r = run(kInfer + " measure" + runs + " --frames " + (kDir / "frames" / "scene_00000" / "hfcf.png").string() +
          " --calib " + (kDir / "frames" / "calibration.yaml").string() + " --rig " +
          (kDir / "frames" / "rig.yaml").string() + " --crop none --out " + cap);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(
      std::system((HSURE_PYTHON " " HSURE_SOURCE_DIR "/tests/reference/same_frame.py " + all + " " + cap).c_str()), 0);

  // Captures imported with a rig that gives only what phase shifting needs
  // (no pitches, no camera section, no carriers) are measured whole by
  // default; FTP, which needs the carriers, refuses them and says why.
  {
    YAML::Node rig = YAML::LoadFile((kDir / "frames" / "rig.yaml").string());
    rig["projector"].remove("pitch_mm");
    rig.remove("camera");
    rig["fringes"].remove("carrier_periods_px");
    std::ofstream(kDir / "frames" / "rig-psp-only.yaml") << YAML::Dump(rig) << "\n";
    YAML::Node manifest = YAML::LoadFile((kDir / "frames" / "manifest.yaml").string());
    manifest["rig"] = "rig-psp-only.yaml";
    std::ofstream(kDir / "frames" / "manifest-psp-only.yaml") << YAML::Dump(manifest) << "\n";
  }
  const std::string imported = (kDir / "imported.h5").string(), whole = (kDir / "imported-pred.h5").string();
  r = run(kData + " import --quiet --manifest " + (kDir / "frames" / "manifest-psp-only.yaml").string() + " --out " +
          imported);
  ASSERT_EQ(r.code, 0) << r.output;
  r = run(kInfer + " measure" + runs + " --data " + imported + " --out " + whole);
  ASSERT_EQ(r.code, 0) << r.output;
  r = run(kInfer + " ftp --data " + imported + " --out " + (kDir / "imported-ftp.h5").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("add fringes.carrier_periods_px to the rig"), std::string::npos) << r.output;
  // Every file records the code that made it: h5py reads the version and
  // commit that --version prints from a dataset and a prediction.
  const auto version = run(kInfer + " --version");
  ASSERT_EQ(version.code, 0);
  for (const std::string& exe : {kData, kTrain, kEval})
    EXPECT_EQ(run(exe + " --version").output, version.output) << exe;
  EXPECT_EQ(std::system((HSURE_PYTHON " " HSURE_SOURCE_DIR "/tests/reference/file_version.py '" + version.output +
                         "' " + imported + " " + whole)
                            .c_str()),
            0);
  // An imported dataset is measured whole by default (--split auto).
  const infer::PredictionReader measured_whole(whole);
  EXPECT_EQ(measured_whole.attributes().value("split", ""), "all");
  EXPECT_EQ(measured_whole.size(), 20);

  // Streaming (decode, networks and writing in a pipeline) gives the same file contents.
  const std::string streamed = (kDir / "streamed.h5").string();
  r = run(kInfer + " measure" + runs + " --data " + ds + " --split all --batch 1 --stream --out " + streamed);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("frames per second"), std::string::npos);
  EXPECT_TRUE(same_datasets(all, streamed, "scene_index phase_abs s2_phi height_mm"));

  // Recalibration on the val split, then applied at inference.
  const std::string val = (kDir / "val.h5").string();
  ASSERT_EQ(run(kInfer + " measure" + runs + " --data " + ds + " --split val --out " + val).code, 0);
  r = run(kEval + " --data " + ds + " --pred val=" + val + " --fit-recalibration val");
  ASSERT_EQ(r.code, 0) << r.output;
  const infer::RecalibrationFor ensemble =
      infer::RecalibrationFor::OfPrediction(infer::PredictionReader(val).attributes(), 0);
  ASSERT_EQ(ensemble.snapshot_files.size(), 2u);
  const fpp::VarianceMap map = infer::read_recalibration((kDir / "run-high").string(), ensemble).map;
  EXPECT_FALSE(map.identity());
  const fpp::HeightStepModel model =
      infer::height_step_model_of(*infer::recalibration_for((kDir / "run-high").string(), ensemble));
  EXPECT_FALSE(model.identity());
  // Measured with it: each pixel's s2_phi is the raw one under the
  // height-step model (of the height measured there), times the map's scale
  // at that.
  const std::string val_recal = (kDir / "val-recalibrated.h5").string();
  ASSERT_EQ(run(kInfer + " measure" + runs + " --data " + ds + " --split val --out " + val_recal).code, 0);
  {
    const infer::PredictionReader raw(val), recal(val_recal);
    const cv::Mat a = raw.map("/s2_phi", 0, 0), b = recal.map("/s2_phi", 0, 0),
                  step = fpp::height_step_mm(recal.map("/height_mm", 0), recal.mask(0));
    for (int k = 0; k < static_cast<int>(a.total()); ++k) {
      const double v = model.apply(a.at<float>(k), step.at<float>(k));
      EXPECT_NEAR(b.at<float>(k), v * map.scale_at(v), 1e-5 * b.at<float>(k)) << k;
    }
  }
  // Fitted again on the recalibrated prediction: the same map, since the fit
  // recomputes the raw variance.
  ASSERT_EQ(run(kEval + " --data " + ds + " --pred val=" + val_recal + " --fit-recalibration val").code, 0);
  const fpp::VarianceMap refit = infer::read_recalibration((kDir / "run-high").string(), ensemble).map;
  ASSERT_EQ(refit.scale.size(), map.scale.size());
  for (std::size_t k = 0; k < map.scale.size(); ++k) {
    EXPECT_DOUBLE_EQ(refit.s2_phi[k], map.s2_phi[k]);
    EXPECT_DOUBLE_EQ(refit.scale[k], map.scale[k]);
  }

  // A fit holds only for predictions made the way it was fitted on: the
  // 2-snapshot ensemble's fit is not applied to the last snapshot alone (its
  // s2_phi stays raw, with a warning saying why), and hsure-eval lists the
  // recalibrated intervals for the ensemble only.
  {
    const std::string single_raw = (kDir / "val-single-raw.h5").string(), single = (kDir / "val-single.h5").string();
    ASSERT_EQ(run(kInfer + " measure" + runs + " --data " + ds + " --split val --snapshots last --no-recalibration" +
                  " --out " + single_raw)
                  .code,
              0);
    r = run(kInfer + " measure" + runs + " --data " + ds + " --split val --snapshots last --out " + single);
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("not applied: it was fitted for the ensemble of 2 snapshots"), std::string::npos)
        << r.output;
    EXPECT_TRUE(same_datasets(single_raw, single, "s2_phi"));
    std::string skipped;
    EXPECT_TRUE(infer::read_recalibration((kDir / "run-high").string(),
                                          infer::RecalibrationFor::Of({ensemble.snapshot_files.back()}, 0), &skipped)
                    .map.identity());
    EXPECT_NE(skipped.find("the single snapshot"), std::string::npos) << skipped;
    const std::string report = (kDir / "report-kinds").string();
    ASSERT_EQ(
        run(kEval + " --data " + ds + " --pred ensemble=" + val_recal + " --pred single=" + single + " --out " + report)
            .code,
        0);
    const auto j = nlohmann::json::parse(std::ifstream(report + "/report.json"));
    ASSERT_EQ(j["methods"].size(), 2u);
    for (const auto& m : j["methods"]) {
      const bool is_ensemble = m["name"] == "ensemble";
      for (const auto& f : m["frequencies"])
        EXPECT_EQ(f["uncertainty"].contains("phi_interval_recalibrated"), is_ensemble) << m["name"] << f["name"];
    }

    // The single snapshot fitted too: each kind then has its own fit in the
    // same file, and fitting a kind again replaces its fit.
    const infer::RecalibrationFor last = infer::RecalibrationFor::Of({ensemble.snapshot_files.back()}, 0);
    for (int fit = 0; fit < 2; ++fit) {
      r = run(kEval + " --data " + ds + " --pred val=" + single_raw + " --fit-recalibration val");
      ASSERT_EQ(r.code, 0) << r.output;
      EXPECT_EQ(infer::read_recalibration_fits((kDir / "run-high").string()).size(), 2u);
    }
    const fpp::VarianceMap single_map = infer::read_recalibration((kDir / "run-high").string(), last).map;
    EXPECT_FALSE(single_map.identity());
    EXPECT_NE(single_map.scale, map.scale);
    const fpp::VarianceMap kept = infer::read_recalibration((kDir / "run-high").string(), ensemble).map;
    EXPECT_EQ(kept.s2_phi, map.s2_phi);
    EXPECT_EQ(kept.scale, map.scale);
    const std::string single_recal = (kDir / "val-single-recalibrated.h5").string();
    r = run(kInfer + " measure" + runs + " --data " + ds + " --split val --snapshots last --out " + single_recal);
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_EQ(r.output.find("not applied"), std::string::npos) << r.output;
    {
      const fpp::HeightStepModel single_model =
          infer::height_step_model_of(*infer::recalibration_for((kDir / "run-high").string(), last));
      const infer::PredictionReader raw(single_raw), recal(single_recal);
      const cv::Mat a = raw.map("/s2_phi", 0, 0), b = recal.map("/s2_phi", 0, 0),
                    step = fpp::height_step_mm(recal.map("/height_mm", 0), recal.mask(0));
      for (int k = 0; k < static_cast<int>(a.total()); ++k) {
        const double v = single_model.apply(a.at<float>(k), step.at<float>(k));
        EXPECT_NEAR(b.at<float>(k), v * single_map.scale_at(v), 1e-5 * b.at<float>(k)) << k;
      }
    }
    const std::string both = (kDir / "report-both").string();
    ASSERT_EQ(run(kEval + " --data " + ds + " --pred ensemble=" + val_recal + " --pred single=" + single_recal +
                  " --out " + both)
                  .code,
              0);
    for (const auto& m : nlohmann::json::parse(std::ifstream(both + "/report.json"))["methods"])
      for (const auto& f : m["frequencies"])
        EXPECT_TRUE(f["uncertainty"].contains("phi_interval_recalibrated")) << m["name"] << f["name"];

    // A file of one fit, as written before a file could hold several, reads as a list of one.
    const fs::path file = kDir / "run-high" / "recalibration.json";
    const nlohmann::json fits = infer::read_recalibration_fits((kDir / "run-high").string());
    for (const auto& fit : fits)
      if (infer::recalibration_mismatch(fit, ensemble).empty()) std::ofstream(file) << fit.dump(2) << "\n";
    EXPECT_EQ(infer::read_recalibration_fits((kDir / "run-high").string()).size(), 1u);
    EXPECT_EQ(infer::read_recalibration((kDir / "run-high").string(), ensemble).map.scale, map.scale);
    EXPECT_TRUE(infer::read_recalibration((kDir / "run-high").string(), last).map.identity());
    // Written again from there: the old fit kept beside the new one.
    ASSERT_EQ(run(kEval + " --data " + ds + " --pred val=" + single_raw + " --fit-recalibration val").code, 0);
    EXPECT_EQ(infer::read_recalibration_fits((kDir / "run-high").string()).size(), 2u);
    // A file that is not JSON is left as it is and the fit refused.
    const std::string text = "{ not json";
    std::ofstream(kDir / "run-mid" / "recalibration.json") << text;
    const auto text_of = [](const fs::path& f) {
      std::ifstream in(f);
      return std::string(std::istreambuf_iterator<char>(in), {});
    };
    // (run-high holds one fit in the older form, which any write would change)
    for (const auto& fit : fits)
      if (infer::recalibration_mismatch(fit, ensemble).empty()) std::ofstream(file) << fit.dump(2) << "\n";
    const std::string high_before = text_of(file);
    r = run(kEval + " --data " + ds + " --pred val=" + single_raw + " --fit-recalibration val");
    EXPECT_NE(r.code, 0);
    EXPECT_NE(r.output.find("is not JSON"), std::string::npos) << r.output;
    // Nothing written: neither the file that is not JSON nor the one read before it.
    EXPECT_EQ(text_of(file), high_before);
    std::ifstream back(kDir / "run-mid" / "recalibration.json");
    EXPECT_EQ(std::string(std::istreambuf_iterator<char>(back), {}), text);
    fs::remove(kDir / "run-mid" / "recalibration.json");
    ASSERT_EQ(run(kEval + " --data " + ds + " --pred val=" + val + " --fit-recalibration val").code, 0);
  }

  // Precision weights: each pixel's means are the two snapshots' own (their
  // predictions alone) weighted by 1 / their variances, the file says how
  // it was combined, and the equal-weight ensemble's fit is not applied to it.
  {
    const std::string precision = (kDir / "val-precision.h5").string(),
                      precision_raw = (kDir / "val-precision-raw.h5").string();
    r = run(kInfer + " measure" + runs + " --data " + ds + " --split val --ensemble-weights precision --out " +
            precision);
    ASSERT_EQ(r.code, 0) << r.output;
    EXPECT_NE(r.output.find("this prediction is the ensemble of 2 snapshots"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("weighted by precision"), std::string::npos) << r.output;
    ASSERT_EQ(run(kInfer + " measure" + runs + " --data " + ds +
                  " --split val --ensemble-weights precision --no-recalibration --out " + precision_raw)
                  .code,
              0);
    EXPECT_TRUE(same_datasets(precision, precision_raw, "s2_phi"));
    std::vector<std::string> alone;
    for (const char* k : {"1", "2"}) {
      alone.push_back((kDir / (std::string("val-only") + k + ".h5")).string());
      ASSERT_EQ(run(kInfer + " measure" + runs + " --data " + ds + " --split val --snapshots only:" + k +
                    " --no-recalibration --out " + alone.back())
                    .code,
                0);
    }
    const infer::PredictionReader p(precision), a(alone[0]), b(alone[1]);
    EXPECT_EQ(p.attributes().value("ensemble_weights", ""), "precision");
    EXPECT_EQ(infer::PredictionReader(val).attributes().value("ensemble_weights", ""), "equal");
    // The two weightings differ by little on these tiny networks (similar
    // variances), so the means must match the precision weights much more
    // closely than the equal ones.
    double off_precision = 0, off_equal = 0;
    for (int f = 0; f < 3; ++f)
      for (const char* c : {"n", "d"}) {
        const std::string mean = std::string("/mu_") + c, variance = std::string("/s2_data_") + c;
        const cv::Mat mu = p.map(mean, 0, f), m1 = a.map(mean, 0, f), m2 = b.map(mean, 0, f),
                      v1 = a.map(variance, 0, f), v2 = b.map(variance, 0, f);
        for (int k = 0; k < static_cast<int>(mu.total()); ++k) {
          const double w1 = 1.0 / v1.at<float>(k), w2 = 1.0 / v2.at<float>(k);
          const double weighted = (w1 * m1.at<float>(k) + w2 * m2.at<float>(k)) / (w1 + w2),
                       equal = 0.5 * (m1.at<float>(k) + m2.at<float>(k));
          EXPECT_NEAR(mu.at<float>(k), weighted, 1e-5) << f << c << k;
          off_precision = std::max(off_precision, std::abs(mu.at<float>(k) - weighted));
          off_equal = std::max(off_equal, std::abs(mu.at<float>(k) - equal));
        }
      }
    EXPECT_GT(off_equal, 1e-6);
    EXPECT_LT(off_precision, 0.1 * off_equal) << off_precision << " " << off_equal;
  }

  // Refusals: runs in the wrong order, a prediction from another dataset.
  r = run(kInfer + " measure --run " + (kDir / "run-mid").string() + " --run " + (kDir / "run-high").string() +
          " --run " + (kDir / "run-low").string() + " --data " + ds + " --out " + (kDir / "bad.h5").string());
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.output.find("expected 'high'"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(kDir / "bad.h5"));
}
