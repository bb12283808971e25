#pragma once
// Data-parallel training on LibTorch's own c10d process groups: Gloo for CPU
// tensors, NCCL for CUDA ones (docs/distributed.md). A single process creates
// no process group; every collective is then a no-op.
#include <torch/torch.h>

#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace hsure::train {

// Where this process stands in the job, from the environment the launcher set.
struct DistEnv {
  int rank = 0, world_size = 1, local_rank = 0;
  int local_world_size = 1;  // processes on this node: they share its cores
  std::string master_addr = "127.0.0.1";
  int master_port = 29500;
  std::string launcher = "single";  // torchrun | slurm | single

  bool distributed() const { return world_size > 1; }
  // torchrun's RANK, WORLD_SIZE, LOCAL_RANK, LOCAL_WORLD_SIZE, MASTER_ADDR,
  // MASTER_PORT; else Slurm's SLURM_PROCID, SLURM_NTASKS, SLURM_LOCALID,
  // SLURM_NTASKS_PER_NODE with MASTER_ADDR (or SLURM_LAUNCH_NODE_IPADDR) and
  // MASTER_PORT; else one process. Throws for a partial or inconsistent set.
  static DistEnv from_environment(const std::function<const char*(const char*)>& getenv = std::getenv);
};

class Group {
 public:
  Group();  // one process
  // Rendezvous at env.master_addr:master_port. `timeout` bounds the
  // rendezvous and every collective: a rank that died or hung makes the
  // others throw instead of waiting forever.
  Group(const DistEnv& env, torch::Device device, std::chrono::milliseconds timeout);
  ~Group();
  Group(const Group&) = delete;
  Group& operator=(const Group&) = delete;

  int rank() const;
  int size() const;
  bool distributed() const { return size() > 1; }
  // In place; `what` names the operation in the error message.
  void broadcast(std::vector<torch::Tensor>& tensors, const std::string& what);  // from rank 0
  void all_reduce_sum(std::vector<torch::Tensor>& tensors, const std::string& what);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Gradients averaged over the group after backward, as a few flat buckets of
// at most bucket_bytes each instead of one collective per parameter.
class GradBuckets {
 public:
  GradBuckets(std::vector<torch::Tensor> parameters, int64_t bucket_bytes = 25 << 20);
  std::size_t count() const { return buckets_.size(); }
  void all_reduce_mean(Group& group);

 private:
  std::vector<torch::Tensor> params_;
  std::vector<std::vector<std::size_t>> buckets_;  // parameter indices per bucket
};

}  // namespace hsure::train
