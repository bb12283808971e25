// The data-parallel pieces: launcher environments, the replica sampler, and
// real c10d Gloo collectives between two threads of this process (the
// two-process training equivalence is in test_train_cli).
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <map>
#include <set>
#include <thread>

#include "train/distributed.h"
#include "train/trainer.h"
#include "util/error.h"

using namespace hsure;
using namespace hsure::train;

namespace {

DistEnv parse(const std::map<std::string, std::string>& vars) {
  return DistEnv::from_environment([&](const char* name) -> const char* {
    const auto it = vars.find(name);
    return it == vars.end() ? nullptr : it->second.c_str();
  });
}

int free_port() { return 20000 + static_cast<int>(::getpid() % 20000); }

// Runs body(group) on ranks 0..size-1, one thread each, in one Gloo group.
void with_group(int size, int port, const std::function<void(Group&)>& body) {
  std::vector<std::thread> ranks;
  std::vector<std::string> errors(size);
  for (int r = 0; r < size; ++r)
    ranks.emplace_back([&, r] {
      try {
        DistEnv env;
        env.rank = r;
        env.world_size = size;
        env.master_port = port;
        Group g(env, torch::kCPU, std::chrono::seconds(20));
        body(g);
      } catch (const std::exception& e) {
        errors[r] = e.what();
      }
    });
  for (auto& t : ranks) t.join();
  for (int r = 0; r < size; ++r) EXPECT_EQ(errors[r], "") << "rank " << r;
}

}  // namespace

TEST(DistEnv, ReadsTorchrunAndSlurmVariables) {
  DistEnv e = parse({});
  EXPECT_FALSE(e.distributed());
  EXPECT_EQ(e.launcher, "single");

  e = parse({{"RANK", "3"},
             {"WORLD_SIZE", "4"},
             {"LOCAL_RANK", "1"},
             {"LOCAL_WORLD_SIZE", "2"},
             {"MASTER_ADDR", "10.0.0.7"},
             {"MASTER_PORT", "1234"}});
  EXPECT_EQ(e.launcher, "torchrun");
  EXPECT_EQ(e.rank, 3);
  EXPECT_EQ(e.world_size, 4);
  EXPECT_EQ(e.local_rank, 1);
  EXPECT_EQ(e.local_world_size, 2);
  EXPECT_EQ(e.master_addr, "10.0.0.7");
  EXPECT_EQ(e.master_port, 1234);

  e = parse({{"SLURM_PROCID", "5"},
             {"SLURM_NTASKS", "8"},
             {"SLURM_LOCALID", "1"},
             {"SLURM_NTASKS_PER_NODE", "4"},
             {"SLURM_LAUNCH_NODE_IPADDR", "10.1.2.3"}});
  EXPECT_EQ(e.launcher, "slurm");
  EXPECT_EQ(e.rank, 5);
  EXPECT_EQ(e.world_size, 8);
  EXPECT_EQ(e.local_rank, 1);
  EXPECT_EQ(e.local_world_size, 4);
  EXPECT_EQ(e.master_addr, "10.1.2.3");
  EXPECT_EQ(e.master_port, 29500);
  // MASTER_ADDR wins over the launch node; a heterogeneous task count does not divide the cores.
  e = parse({{"SLURM_PROCID", "0"},
             {"SLURM_NTASKS", "3"},
             {"SLURM_NTASKS_PER_NODE", "2(x1),1"},
             {"MASTER_ADDR", "node01"},
             {"SLURM_LAUNCH_NODE_IPADDR", "10.1.2.3"}});
  EXPECT_EQ(e.master_addr, "node01");
  EXPECT_EQ(e.local_world_size, 1);
  // One task needs no master.
  EXPECT_NO_THROW(parse({{"SLURM_PROCID", "0"}, {"SLURM_NTASKS", "1"}}));
}

TEST(DistEnv, RejectsPartialOrInconsistentEnvironments) {
  auto message = [](const std::map<std::string, std::string>& vars) {
    try {
      parse(vars);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message({{"RANK", "0"}}).find("RANK and WORLD_SIZE must be set together"), std::string::npos);
  EXPECT_NE(message({{"RANK", "2"}, {"WORLD_SIZE", "2"}, {"MASTER_ADDR", "h"}}).find("not below the world size"),
            std::string::npos);
  EXPECT_NE(message({{"RANK", "0"}, {"WORLD_SIZE", "2"}}).find("needs MASTER_ADDR"), std::string::npos);
  EXPECT_NE(message({{"RANK", "x"}, {"WORLD_SIZE", "2"}}).find("RANK='x' is not a non-negative integer"),
            std::string::npos);
  EXPECT_NE(
      message({{"RANK", "0"}, {"WORLD_SIZE", "2"}, {"MASTER_ADDR", "h"}, {"MASTER_PORT", "70000"}}).find("MASTER_PORT"),
      std::string::npos);
}

TEST(ReplicaBatches, EqualSharesCoverTheSetAndReshufflePerEpoch) {
  const int64_t n = 23, b = 3;
  for (int replicas : {1, 2, 4}) {
    std::multiset<int64_t> seen;
    std::size_t steps = 0;
    for (int r = 0; r < replicas; ++r) {
      const auto batches = replica_batches(n, b, 7, 0, replicas, r);
      if (r == 0) steps = batches.size();
      EXPECT_EQ(batches.size(), steps) << "every replica takes part in every step";
      int64_t count = 0;
      for (const auto& batch : batches) {
        count += static_cast<int64_t>(batch.size());
        for (auto i : batch) seen.insert(i);
      }
      EXPECT_EQ(count, (n + replicas - 1) / replicas);
      // Deterministic in (seed, epoch): what a resumed run and every rank rely on.
      EXPECT_EQ(batches, replica_batches(n, b, 7, 0, replicas, r));
    }
    for (int64_t i = 0; i < n; ++i)
      EXPECT_GE(seen.count(i), 1u) << "image " << i << " with " << replicas << " replicas";
    EXPECT_EQ(static_cast<int64_t>(seen.size()), (n + replicas - 1) / replicas * replicas)
        << "padding only to equal shares";
  }
  EXPECT_NE(replica_batches(n, b, 7, 0, 1, 0), replica_batches(n, b, 7, 1, 1, 0));
  EXPECT_NE(replica_batches(n, b, 7, 0, 1, 0), replica_batches(n, b, 8, 0, 1, 0));
}

TEST(Group, GlooBroadcastAllReduceAndBucketedGradientMean) {
  with_group(2, free_port(), [](Group& g) {
    EXPECT_EQ(g.size(), 2);
    std::vector<torch::Tensor> t = {torch::full({3}, g.rank() == 0 ? 7.0 : -1.0), torch::full({2, 2}, 1.0 + g.rank())};
    g.broadcast(t, "test broadcast");
    EXPECT_TRUE(torch::equal(t[0], torch::full({3}, 7.0)));
    EXPECT_TRUE(torch::equal(t[1], torch::full({2, 2}, 1.0)));
    std::vector<torch::Tensor> s = {torch::arange(5, torch::kFloat64) * (g.rank() + 1)};
    g.all_reduce_sum(s, "test sum");
    EXPECT_TRUE(torch::equal(s[0], torch::arange(5, torch::kFloat64) * 3));

    // Parameters of several shapes, one channels-last, a bucket limit that forces several buckets.
    std::vector<torch::Tensor> params = {torch::zeros({4, 3, 3, 3}).contiguous(at::MemoryFormat::ChannelsLast),
                                         torch::zeros({4}), torch::zeros({10, 4}), torch::zeros({2})};
    for (auto& p : params) {
      p.set_requires_grad(true);
      p.mutable_grad() = torch::empty_like(p);
    }
    auto grad_of = [](const torch::Tensor& p, int rank) {
      return torch::arange(p.numel(), torch::kFloat32).view(p.sizes()) * (rank == 0 ? 1.0 : 3.0) + rank;
    };
    for (auto& p : params) p.mutable_grad().copy_(grad_of(p, g.rank()));
    // 432, 16, 160 and 8 bytes: a parameter larger than the limit gets a bucket of its own.
    GradBuckets buckets(params, 100);
    EXPECT_EQ(buckets.count(), 4u);
    EXPECT_EQ(GradBuckets(params, 1 << 20).count(), 1u);
    buckets.all_reduce_mean(g);
    for (auto& p : params) EXPECT_TRUE(torch::allclose(p.grad(), (grad_of(p, 0) + grad_of(p, 1)) / 2));
  });
}

TEST(Group, ARankThatNeverArrivesFailsTheRendezvousWithinTheTimeout) {
  DistEnv env;
  env.rank = 0;
  env.world_size = 2;
  env.master_port = free_port() + 1;
  const auto t0 = std::chrono::steady_clock::now();
  try {
    Group g(env, torch::kCPU, std::chrono::seconds(2));
    ADD_FAILURE() << "a group of 2 formed with one rank";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("rank 0 of 2"), std::string::npos) << e.what();
  }
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 10.0);
}
