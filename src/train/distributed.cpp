#include "train/distributed.h"

// LibTorch's CMake targets define USE_C10D_<backend> for the backends its
// build has; their headers also need the backend's own (Debian: libgloo-dev;
// CUDA wheels: nvidia-nccl), hence the second test.
#if defined(USE_C10D_GLOO) && __has_include(<gloo/config.h>)
#define HSURE_HAVE_GLOO
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#endif
#if defined(USE_C10D_NCCL) && __has_include(<nccl.h>)
#define HSURE_HAVE_NCCL
#include <torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp>
#endif
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
// LibTorch builds that log through glog (Debian's) print c10d's own copy of
// a connection failure, after glog's "Logging before InitGoogleLogging()"
// notice, before throwing the error we report with what to do.
#if defined(C10_USE_GLOG) && __has_include(<glog/logging.h>)
#define HSURE_QUIET_GLOG
#include <glog/logging.h>
#endif

#include <iomanip>
#include <sstream>
#include <thread>

#include "util/error.h"

namespace hsure::train {

namespace {

// Silences glog below FATAL while alive (see HSURE_QUIET_GLOG above).
class QuietGlog {
 public:
#ifdef HSURE_QUIET_GLOG
  QuietGlog() : saved_(FLAGS_minloglevel) {
    if (!google::IsGoogleLoggingInitialized()) google::InitGoogleLogging("hsure");
    FLAGS_minloglevel = google::GLOG_FATAL;
  }
  ~QuietGlog() { FLAGS_minloglevel = saved_; }

 private:
  int saved_;
#endif
};

std::string seconds(std::chrono::milliseconds t) {
  std::ostringstream s;
  s << t.count() / 1000.0 << " s";
  return s.str();
}

// LibTorch's errors carry a C++ backtrace that says nothing to a user.
std::string message_of(const std::exception& e) {
  if (const auto* c = dynamic_cast<const c10::Error*>(&e)) return c->what_without_backtrace();
  return e.what();
}

int env_int(const char* name, const char* value) {
  std::size_t used = 0;
  int v = -1;
  try {
    v = std::stoi(value, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  check(used > 0 && used == std::string(value).size() && v >= 0,
        std::string("environment variable ") + name + "='" + value + "' is not a non-negative integer");
  return v;
}

}  // namespace

DistEnv DistEnv::from_environment(const std::function<const char*(const char*)>& getenv) {
  DistEnv e;
  const char *rank = getenv("RANK"), *world = getenv("WORLD_SIZE");
  const char *sl_rank = getenv("SLURM_PROCID"), *sl_world = getenv("SLURM_NTASKS");
  if (rank || world) {
    check(rank && world, "RANK and WORLD_SIZE must be set together (as torchrun does)");
    e.launcher = "torchrun";
    e.rank = env_int("RANK", rank);
    e.world_size = env_int("WORLD_SIZE", world);
    const char* local = getenv("LOCAL_RANK");
    e.local_rank = local ? env_int("LOCAL_RANK", local) : e.rank;
    const char* local_world = getenv("LOCAL_WORLD_SIZE");
    e.local_world_size = local_world ? env_int("LOCAL_WORLD_SIZE", local_world) : 1;
  } else if (sl_rank && sl_world) {
    e.launcher = "slurm";
    e.rank = env_int("SLURM_PROCID", sl_rank);
    e.world_size = env_int("SLURM_NTASKS", sl_world);
    const char* local = getenv("SLURM_LOCALID");
    e.local_rank = local ? env_int("SLURM_LOCALID", local) : 0;
    // Heterogeneous jobs write e.g. "2(x3),1": then the cores are not divided.
    const char* per_node = getenv("SLURM_NTASKS_PER_NODE");
    if (per_node && std::string(per_node).find_first_not_of("0123456789") == std::string::npos && *per_node)
      e.local_world_size = env_int("SLURM_NTASKS_PER_NODE", per_node);
  } else {
    return e;
  }
  check(e.world_size >= 1 && e.rank < e.world_size,
        "rank " + std::to_string(e.rank) + " is not below the world size " + std::to_string(e.world_size));
  check(e.local_world_size >= 1, "LOCAL_WORLD_SIZE / SLURM_NTASKS_PER_NODE must be at least 1");
  if (e.world_size == 1) return e;
  const char* addr = getenv("MASTER_ADDR");
  if (!addr && e.launcher == "slurm") addr = getenv("SLURM_LAUNCH_NODE_IPADDR");
  check(addr && *addr, "a " + std::to_string(e.world_size) + "-process " + e.launcher +
                           " job needs MASTER_ADDR (the host of rank 0); see docs/distributed.md");
  e.master_addr = addr;
  if (const char* port = getenv("MASTER_PORT")) e.master_port = env_int("MASTER_PORT", port);
  check(e.master_port > 0 && e.master_port < 65536, "MASTER_PORT must be a TCP port number");
  return e;
}

struct Group::Impl {
  int rank = 0, size = 1;
  torch::Device device = torch::kCPU;
  std::chrono::milliseconds timeout{0};
  c10::intrusive_ptr<c10d::Store> store;
  std::function<c10::intrusive_ptr<c10d::Work>(std::vector<at::Tensor>&)> allreduce, broadcast;

  // Runs collectives, turning any failure into one message that says what to suspect.
  void guard(const std::string& what, const std::function<void()>& collectives) const {
    try {
      collectives();
    } catch (const std::exception& e) {
      throw Error("rank " + std::to_string(rank) + " of " + std::to_string(size) + ": " + what +
                  " failed: another rank died, or did not reach it within the " + seconds(timeout) +
                  " timeout (--dist-timeout): " + message_of(e));
    }
  }
};

Group::Group() : impl_(new Impl) {}

Group::Group(const DistEnv& env, torch::Device device, std::chrono::milliseconds timeout) : impl_(new Impl) {
  impl_->rank = env.rank;
  impl_->size = env.world_size;
  impl_->timeout = timeout;
  impl_->device = device;
  if (!env.distributed()) return;
  const std::string where = env.master_addr + ":" + std::to_string(env.master_port);
  const std::string who = "rank " + std::to_string(env.rank) + " of " + std::to_string(env.world_size);
  // One deadline for the whole rendezvous: joining the store, then every rank
  // counted in on it. The process group is formed only once all are there, so
  // that a missing rank fails within the timeout instead of once per phase
  // (the server's wait for workers and Gloo's own connection wait each took
  // the whole timeout).
  const auto start = std::chrono::steady_clock::now(), deadline = start + timeout;
  // How long this rank actually waited, said beside the timeout it was given.
  const auto waited = [&] {
    std::ostringstream s;
    s << std::fixed << std::setprecision(1)
      << std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() << " s";
    return s.str();
  };
  {
    QuietGlog quiet;
    try {
      c10d::TCPStoreOptions so;
      so.port = static_cast<std::uint16_t>(env.master_port);
      so.isServer = env.rank == 0;
      so.numWorkers = env.world_size;
      so.waitWorkers = false;
      so.timeout = timeout;
      impl_->store = c10::make_intrusive<c10d::TCPStore>(env.master_addr, so);
    } catch (const std::exception& e) {
      throw Error(who + ": cannot meet the other ranks at " + where + " (MASTER_ADDR:MASTER_PORT) within " +
                  seconds(timeout) + " (--dist-timeout; gave up after " + waited() + "): " + message_of(e));
    }
    int64_t arrived = 0;
    try {
      arrived = impl_->store->add("hsure/arrived", 1);
      while (arrived < env.world_size && std::chrono::steady_clock::now() < deadline) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        arrived = impl_->store->add("hsure/arrived", 0);
      }
    } catch (const std::exception& e) {
      throw Error(who + ": lost the store at " + where + " while waiting for the other ranks: " + message_of(e));
    }
    check(arrived >= env.world_size,
          who + ": only " + std::to_string(arrived) + " of " + std::to_string(env.world_size) + " ranks reached " +
              where + " within " + seconds(timeout) + " (--dist-timeout; gave up after " + waited() +
              "): did every rank start, with the same MASTER_ADDR, MASTER_PORT and WORLD_SIZE?");
  }
  if (device.is_cuda()) {
#ifdef HSURE_HAVE_NCCL
    auto opts = c10d::ProcessGroupNCCL::Options::create();
    opts->timeout = timeout;
    auto pg = c10::make_intrusive<c10d::ProcessGroupNCCL>(impl_->store, env.rank, env.world_size, opts);
    impl_->allreduce = [pg](std::vector<at::Tensor>& t) { return pg->allreduce(t); };
    impl_->broadcast = [pg](std::vector<at::Tensor>& t) { return pg->broadcast(t); };
#else
    throw Error(
        "this build has no NCCL process group: rebuild against a LibTorch with NCCL (docs/distributed.md) or "
        "train with --device cpu");
#endif
  } else {
#ifdef HSURE_HAVE_GLOO
    try {
      auto opts = c10d::ProcessGroupGloo::Options::create(timeout);
      // Each rank binds its own interface: GLOO_SOCKET_IFNAME as in PyTorch,
      // loopback for a one-machine job, else the address of this host's name.
      const char* ifname = std::getenv("GLOO_SOCKET_IFNAME");
      if (ifname && *ifname)
        opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(ifname));
      else if (env.master_addr == "127.0.0.1" || env.master_addr == "localhost")
        opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
      else
        opts->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
      auto pg = c10::make_intrusive<c10d::ProcessGroupGloo>(impl_->store, env.rank, env.world_size, opts);
      impl_->allreduce = [pg](std::vector<at::Tensor>& t) { return pg->allreduce(t); };
      impl_->broadcast = [pg](std::vector<at::Tensor>& t) { return pg->broadcast(t); };
    } catch (const std::exception& e) {
      throw Error("rank " + std::to_string(env.rank) + " of " + std::to_string(env.world_size) +
                  ": cannot form the Gloo process group via " + where + " within " + seconds(timeout) +
                  " (did every rank start, with the same MASTER_ADDR and MASTER_PORT?): " + message_of(e));
    }
#else
    throw Error(
        "this build has no Gloo process group (install libgloo-dev and rebuild): multi-process CPU training "
        "is unavailable");
#endif
  }
}

Group::~Group() = default;

int Group::rank() const { return impl_->rank; }
int Group::size() const { return impl_->size; }

namespace {
// NCCL takes tensors of its device only: others travel through a copy there.
std::vector<torch::Tensor> on_device(const std::vector<torch::Tensor>& tensors, torch::Device device) {
  std::vector<torch::Tensor> out;
  for (const auto& t : tensors) out.push_back(t.device() == device ? t : t.to(device));
  return out;
}
void copy_back(std::vector<torch::Tensor>& tensors, const std::vector<torch::Tensor>& moved) {
  for (std::size_t i = 0; i < tensors.size(); ++i)
    if (!moved[i].is_same(tensors[i])) tensors[i].copy_(moved[i]);
}
}  // namespace

void Group::broadcast(std::vector<torch::Tensor>& tensors, const std::string& what) {
  if (!distributed()) return;
  auto moved = on_device(tensors, impl_->device);
  impl_->guard(what, [&] {
    for (auto& t : moved) {
      std::vector<at::Tensor> one = {t};
      impl_->broadcast(one)->wait();
    }
  });
  copy_back(tensors, moved);
}

void Group::all_reduce_sum(std::vector<torch::Tensor>& tensors, const std::string& what) {
  if (!distributed()) return;
  auto moved = on_device(tensors, impl_->device);
  impl_->guard(what, [&] {
    // All launched before the first wait, so the buckets' transfers overlap.
    std::vector<c10::intrusive_ptr<c10d::Work>> works;
    for (auto& t : moved) {
      std::vector<at::Tensor> one = {t};
      works.push_back(impl_->allreduce(one));
    }
    for (auto& w : works) w->wait();
  });
  copy_back(tensors, moved);
}

GradBuckets::GradBuckets(std::vector<torch::Tensor> parameters, int64_t bucket_bytes) : params_(std::move(parameters)) {
  int64_t bytes = bucket_bytes;
  for (std::size_t i = 0; i < params_.size(); ++i) {
    const int64_t b = params_[i].numel() * params_[i].element_size();
    if (buckets_.empty() || bytes + b > bucket_bytes ||
        params_[i].scalar_type() != params_[buckets_.back()[0]].scalar_type()) {
      buckets_.emplace_back();
      bytes = 0;
    }
    buckets_.back().push_back(i);
    bytes += b;
  }
}

void GradBuckets::all_reduce_mean(Group& group) {
  if (!group.distributed()) return;
  std::vector<torch::Tensor> flats;
  for (const auto& bucket : buckets_) {
    std::vector<torch::Tensor> parts;
    for (std::size_t i : bucket) {
      const auto& p = params_[i];
      parts.push_back(p.grad().defined() ? p.grad().reshape(-1) : torch::zeros({p.numel()}, p.options()));
    }
    flats.push_back(torch::cat(parts));
  }
  group.all_reduce_sum(flats, "the gradient all-reduce");
  for (std::size_t k = 0; k < buckets_.size(); ++k) {
    flats[k].div_(group.size());
    int64_t offset = 0;
    for (std::size_t i : buckets_[k]) {
      auto& p = params_[i];
      const auto part = flats[k].narrow(0, offset, p.numel()).view(p.sizes());
      if (p.grad().defined())
        p.mutable_grad().copy_(part);
      else
        p.mutable_grad() = part.clone(at::MemoryFormat::Preserve);
      offset += p.numel();
    }
  }
}

}  // namespace hsure::train
