#include "infer/ensemble.h"

#include <chrono>
#include <cmath>
#include <set>

#include "model/run_directory.h"
#include "model/snapshot.h"
#include "util/error.h"

namespace hsure::infer {

RunModel load_run(const std::string& dir, int last_snapshots, torch::Device device) {
  const model::RunDirectory run_dir(dir);
  const model::RunInfo info = run_dir.read_info();
  RunModel r;
  r.dir = dir;
  r.frequency = info.frequency;
  r.kind = info.kind;
  r.input_size = info.input_size;
  r.logvar_min = info.logvar_min;
  r.logvar_max = info.logvar_max;
  r.device = device;
  std::vector<std::string> files = info.snapshots;
  check(!files.empty(),
        "run '" + dir + "' has no snapshot yet (status: " + info.status + "): finish or resume its training");
  if (last_snapshots < 0) {
    const std::size_t k = static_cast<std::size_t>(-last_snapshots);
    check(k <= files.size(), "run '" + dir + "' has " + std::to_string(files.size()) + " snapshots, snapshot " +
                                 std::to_string(k) + " was asked for");
    files = {files[k - 1]};
  } else if (last_snapshots > 0) {
    check(static_cast<std::size_t>(last_snapshots) <= files.size(),
          "run '" + dir + "' has " + std::to_string(files.size()) + " snapshots, " + std::to_string(last_snapshots) +
              " were asked for");
    files.erase(files.begin(), files.end() - last_snapshots);
  }
  for (const auto& f : files) {
    model::Snapshot s = model::load_snapshot(run_dir.file(f).string(), device);
    check(s.meta.value("kind", "") == r.kind && s.meta.value("frequency", "") == r.frequency &&
              s.meta.value("input_size", std::vector<int64_t>{}) == r.input_size,
          "snapshot '" + f + "' of run '" + dir + "' does not match its run.json (kind, frequency or input size)");
    r.snapshots.push_back(s.net);
    r.snapshot_files.push_back(f);
  }
  return r;
}

void check_runs(const std::vector<RunModel>& runs, const std::vector<std::string>& frequencies) {
  check(runs.size() == frequencies.size(), "a measurement needs one run per frequency (" +
                                               std::to_string(frequencies.size()) + "), got " +
                                               std::to_string(runs.size()));
  std::set<std::string> seen;
  for (std::size_t i = 0; i < runs.size(); ++i) {
    check(runs[i].frequency == frequencies[i],
          "run '" + runs[i].dir + "' was trained on the '" + runs[i].frequency + "' frequency, expected '" +
              frequencies[i] + "': give the runs in the order " + frequencies.front() + ", ..., " + frequencies.back());
    check(runs[i].kind == runs[0].kind, "runs '" + runs[0].dir + "' (" + runs[0].kind + ") and '" + runs[i].dir +
                                            "' (" + runs[i].kind + ") are different networks");
    check(runs[i].input_size == runs[0].input_size,
          "runs '" + runs[0].dir + "' and '" + runs[i].dir + "' were trained on different input sizes");
    check(seen.insert(runs[i].frequency).second, "frequency '" + runs[i].frequency + "' is given twice");
  }
}

namespace {

// The device of the run's networks, x checked against the run.
torch::Device checked_device(const RunModel& run, const torch::Tensor& x, Precision precision) {
  check(x.dim() == 4 && x.size(1) == 1, "network input must be [batch, 1, height, width]");
  check(x.size(2) == run.input_size.at(0) && x.size(3) == run.input_size.at(1),
        "input frames are " + std::to_string(x.size(2)) + "x" + std::to_string(x.size(3)) + " but run '" + run.dir +
            "' was trained on " + std::to_string(run.input_size[0]) + "x" + std::to_string(run.input_size[1]));
  check(precision != Precision::Fp16 || run.device.is_cuda(),
        "fp16 inference needs a CUDA device: use bf16 or fp32 on a CPU");
  return run.device;
}

// The run's trained networks, which release_trained gives up.
std::vector<model::UNet>& trained_networks(RunModel& run) {
  check(!run.snapshots.empty(), "run '" + run.dir + "': its trained networks were released after folding");
  return run.snapshots;
}

// The folded copies in the precision's dtype, built on first use, those of
// all runs given together (model::fold_concurrently).
void ensure_folded(const std::vector<RunModel*>& runs, Precision precision) {
  const torch::ScalarType dtype = model::dtype_of(precision);
  std::vector<model::UNet> trained;
  std::vector<RunModel*> todo;
  for (auto* run : runs)
    if (run->folded.empty() || run->folded_dtype != dtype) {
      todo.push_back(run);
      const auto& nets = trained_networks(*run);
      trained.insert(trained.end(), nets.begin(), nets.end());
    }
  if (todo.empty()) return;
  auto folded = model::fold_concurrently(trained, dtype);
  std::size_t k = 0;
  for (auto* run : todo) {
    run->folded.assign(folded.begin() + k, folded.begin() + k + run->snapshots.size());
    k += run->snapshots.size();
    for (auto& f : run->folded) f->to(run->device);
    run->folded_dtype = dtype;
  }
}

NetworkOutputs to_outputs(const RunModel& run, const std::vector<torch::Tensor>& outs) {
  std::vector<torch::Tensor> cpu;
  for (const auto& o : outs) cpu.push_back(o.to(torch::kCPU, torch::kFloat32));
  const auto y = torch::stack(cpu);  // [T, B, C, H, W]
  NetworkOutputs o;
  o.mu = y.slice(2, 0, 2).contiguous();
  if (run.heteroscedastic()) {
    o.log_s2 = model::bound_log_variance(y.slice(2, 2, 4), run.logvar_min, run.logvar_max).contiguous();
  }
  return o;
}

// The folded networks of all runs, in order, and x on their device (moved
// once), each run checked against x.
std::vector<model::InferenceUNet> folded_networks(std::vector<RunModel>& runs, const torch::Tensor& x,
                                                  Precision precision, torch::Tensor* input) {
  std::vector<model::InferenceUNet> nets;
  torch::Device device = torch::kCPU;
  std::vector<RunModel*> all;
  for (auto& r : runs) {
    device = checked_device(r, x, precision);
    all.push_back(&r);
  }
  ensure_folded(all, precision);
  for (auto& r : runs) nets.insert(nets.end(), r.folded.begin(), r.folded.end());
  *input = x.to(device);
  return nets;
}

}  // namespace

NetworkOutputs run_networks(RunModel& run, const torch::Tensor& x, Precision precision, int mc_passes, bool eager) {
  torch::NoGradGuard ng;
  const auto device = checked_device(run, x, precision);
  const auto input = x.to(device);
  std::vector<torch::Tensor> outs;
  auto once = [&](model::UNet& net) {
    model::AutocastGuard ag(device.type(), precision);
    outs.push_back(net->forward(input));
  };
  if (mc_passes > 0) {
    model::UNet& net = trained_networks(run).back();
    net->eval();
    model::set_dropout_active(net, true);
    for (int t = 0; t < mc_passes; ++t) once(net);
    net->eval();
  } else if (eager) {
    for (auto& net : trained_networks(run)) {
      net->eval();
      once(net);
    }
  } else {
    ensure_folded({&run}, precision);
    for (auto& net : run.folded) outs.push_back(net->forward(input));
  }
  return to_outputs(run, outs);
}

std::vector<NetworkOutputs> run_ensemble(std::vector<RunModel>& runs, const torch::Tensor& x, Precision precision,
                                         int mc_passes, bool eager, int lanes) {
  std::vector<NetworkOutputs> result;
  if (mc_passes > 0 || eager) {
    for (auto& r : runs) result.push_back(run_networks(r, x, precision, mc_passes, eager));
    return result;
  }
  torch::NoGradGuard ng;
  check(lanes >= 0, "the number of lanes must be positive (or 0 for auto)");
  torch::Tensor input;
  auto nets = folded_networks(runs, x, precision, &input);
  const auto outs = model::forward_concurrently(nets, input, lanes);
  std::size_t k = 0;
  for (auto& r : runs) {
    result.push_back(to_outputs(r, {outs.begin() + k, outs.begin() + k + r.folded.size()}));
    k += r.folded.size();
  }
  return result;
}

int prepare_ensemble(std::vector<RunModel>& runs, const std::vector<int64_t>& shape, Precision precision, int lanes) {
  torch::NoGradGuard ng;
  check(lanes >= 0, "the number of lanes must be positive (or 0 for auto)");
  torch::Tensor input;
  auto nets = folded_networks(runs, torch::zeros(shape), precision, &input);
  if (lanes == 0) lanes = model::auto_lanes(nets);
  model::prepare_concurrently(nets, shape, lanes);
  return lanes;
}

void release_trained(std::vector<RunModel>& runs, Precision precision) {
  std::vector<RunModel*> all;
  for (auto& r : runs) all.push_back(&r);
  ensure_folded(all, precision);
  for (auto& r : runs) r.snapshots.clear();
}

int tune_lanes(std::vector<RunModel>& runs, const torch::Tensor& x, Precision precision) {
  torch::Tensor input;
  const int lanes = model::auto_lanes(folded_networks(runs, x, precision, &input));
  run_ensemble(runs, x, precision, 0, false, lanes);
  if (lanes == 1) return 1;
  run_ensemble(runs, x, precision, 0, false, 1);
  auto seconds = [&](int l) {
    const auto t0 = std::chrono::steady_clock::now();
    run_ensemble(runs, x, precision, 0, false, l);
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  return seconds(lanes) < seconds(1) ? lanes : 1;
}

}  // namespace hsure::infer
