#include "model/inference_unet.h"

#include "model/precision.h"
#include "util/error.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <exception>
#include <functional>
#include <mutex>
#include <stdexcept>
#include <thread>

#ifdef HSURE_HAVE_DNNL
#include <omp.h>
#endif

namespace hsure::model {

namespace F = torch::nn::functional;

namespace {

torch::Tensor to_fast(const torch::Tensor& w, torch::ScalarType dtype, at::MemoryFormat format) {
  return w.detach().to(dtype).contiguous(w.dim() == 4 ? format : at::MemoryFormat::Contiguous);
}

// Pixel shuffle (r = 2) of a channels-last tensor in one copy, returning a
// channels-last tensor: ATen's pixel_shuffle returns NCHW, which would cost
// a second full reorder before the next convolution.
torch::Tensor pixel_shuffle_channels_last(const torch::Tensor& x) {
  const int64_t B = x.size(0), C = x.size(1) / 4, H = x.size(2), W = x.size(3);
  return x.permute({0, 2, 3, 1})
      .reshape({B, H, W, C, 2, 2})
      .permute({0, 1, 4, 2, 5, 3})
      .reshape({B, 2 * H, 2 * W, C})
      .permute({0, 3, 1, 2});
}

}  // namespace

InferenceUNetImpl::InferenceUNetImpl(UNet& net, torch::ScalarType dtype, bool use_dnnl,
                                     std::optional<bool> channels_last)
    : depth_(net->options().depth()),
      in_channels_(net->options().in_channels()),
      // oneDNN's bf16 convolution over a single input channel cannot use the
      // AMX tiles: zero channels up to 8 make the first layer 1.7x faster
      // (bench/reference: 1.75 against 1.0 ms at 256 x 256, outputs bitwise equal).
      padded_channels_(std::max<int64_t>(in_channels_, 8)),
      format_(channels_last.value_or(dtype != torch::kFloat32 || cpu_has_avx512()) ? at::MemoryFormat::ChannelsLast
                                                                                   : at::MemoryFormat::Contiguous),
      dtype_(dtype) {
  torch::NoGradGuard ng;
  auto fold = [&](const Conv2d& c, const torch::nn::BatchNorm2d& bn) {
    const auto scale = bn->weight / torch::sqrt(bn->running_var + bn->options.eps());
    const auto w = c->weight * scale.view({-1, 1, 1, 1});
    auto b = bn->bias - bn->running_mean * scale;
    if (c->bias.defined()) b = b + c->bias * scale;
    return Conv{to_fast(w, dtype, format_), to_fast(b, dtype, format_)};
  };
  auto block = [&](ConvBlockImpl* blk) {
    return std::array<Conv, 2>{fold(blk->conv1, blk->bn1), fold(blk->conv2, blk->bn2)};
  };
  for (const auto& m : *net->enc) enc_.push_back(block(m->as<ConvBlockImpl>()));
  {
    auto& first = enc_.front()[0];
    auto w = torch::zeros({first.w.size(0), padded_channels_, first.w.size(2), first.w.size(3)}, first.w.options());
    w.narrow(1, 0, in_channels_).copy_(first.w);
    first.w = w.contiguous(format_);
  }
  bottleneck_ = block(net->bottleneck.get());
  for (std::size_t k = 0; k < net->up->size(); ++k) {
    const auto* u = net->up[k]->as<UpsampleImpl>();
    const int64_t in = u->weight.size(0), out = u->weight.size(1);
    // The exact 1x1-conv form of the 2x2 stride-2 transposed convolution (see
    // UpsampleImpl), with the shared bias repeated over the 4 sub-pixels so
    // that the convolution adds it.
    up_.push_back({to_fast(u->weight.permute({1, 2, 3, 0}).reshape({out * 4, in, 1, 1}), dtype, format_),
                   to_fast(u->bias.repeat_interleave(4), dtype, format_)});
    dec_.push_back(block(net->dec[k]->as<ConvBlockImpl>()));
  }
  head_ = {to_fast(net->head->weight, dtype, format_), to_fast(net->head->bias, dtype, format_)};
  // Registered so that to(device) moves them.
  int i = 0;
  auto reg = [&](Conv& c) {
    c.w = register_buffer("w" + std::to_string(i), c.w);
    c.b = register_buffer("b" + std::to_string(i), c.b);
    ++i;
  };
  for (auto& b : enc_)
    for (auto& c : b) reg(c);
  for (auto& c : bottleneck_) reg(c);
  for (auto& c : up_) reg(c);
  for (auto& b : dec_)
    for (auto& c : b) reg(c);
  reg(head_);
  if (use_dnnl && (dtype == torch::kBFloat16 || dtype == torch::kFloat32) && DnnlUNet::available(dtype)) {
    dnnl_ = std::make_shared<DnnlUNet>(FoldedUNetWeights{enc_, dec_, bottleneck_, up_, head_, in_channels_}, dtype);
    if (!dnnl_->fits()) dnnl_.reset();
  }
}

torch::Tensor InferenceUNetImpl::conv(const torch::Tensor& x, const Conv& c, int64_t padding) const {
  return F::conv2d(x, c.w, F::Conv2dFuncOptions().bias(c.b).padding(padding));
}

torch::Tensor InferenceUNetImpl::conv_relu(const torch::Tensor& x, const Conv& c) const {
  return conv(x, c, 1).relu_();
}

void InferenceUNetImpl::prepare(const std::vector<int64_t>& shape, int workspaces) const {
  if (shape.size() != 4 || shape[1] != in_channels_) throw Error("InferenceUNet::prepare needs a shape [B, C, H, W]");
  if (!dnnl_) return;
  dnnl_->prepare(shape[0], padded_size(shape[2]), padded_size(shape[3]), workspaces);
}

int64_t InferenceUNetImpl::padded_size(int64_t size) const {
  const int64_t m = int64_t(1) << depth_;
  return (size + m - 1) / m * m;
}

torch::Tensor InferenceUNetImpl::forward(torch::Tensor x) {
  torch::NoGradGuard ng;
  if (x.dim() != 4 || x.size(1) != in_channels_) throw Error("InferenceUNet input must be [B, C, H, W]");
  const int64_t H = x.size(2), W = x.size(3);
  const int64_t ph = padded_size(H) - H, pw = padded_size(W) - W;
  if (ph || pw) x = F::pad(x, F::PadFuncOptions({0, pw, 0, ph}).mode(torch::kReplicate));
  if (dnnl_ && x.is_cpu()) {
    auto y = dnnl_->forward(x.to(torch::kFloat32));
    if (y.defined()) return (ph || pw) ? y.slice(2, 0, H).slice(3, 0, W).contiguous() : y;
  }
  x = x.to(dtype_);
  if (padded_channels_ > in_channels_)
    x = torch::cat({x, torch::zeros({x.size(0), padded_channels_ - in_channels_, x.size(2), x.size(3)}, x.options())},
                   1);
  x = x.contiguous(format_);
  const bool channels_last = format_ == at::MemoryFormat::ChannelsLast;
  auto run_block = [&](const torch::Tensor& t, const std::array<Conv, 2>& b) {
    return conv_relu(conv_relu(t, b[0]), b[1]);
  };
  std::vector<torch::Tensor> skips;
  for (const auto& b : enc_) {
    x = run_block(x, b);
    skips.push_back(x);
    x = F::max_pool2d(x, F::MaxPool2dFuncOptions(2).stride(2));
  }
  x = run_block(x, bottleneck_);
  for (std::size_t k = 0; k < up_.size(); ++k) {
    const auto y = conv(x, up_[k], 0);
    x = channels_last ? pixel_shuffle_channels_last(y) : F::pixel_shuffle(y, 2);
    x = run_block(torch::cat({skips[skips.size() - 1 - k], x}, 1), dec_[k]);
  }
  x = conv(x, head_, 0).to(torch::kFloat32).contiguous();
  if (ph || pw) x = x.slice(2, 0, H).slice(3, 0, W).contiguous();
  return x;
}

#ifdef HSURE_HAVE_DNNL
namespace {

// Threads that run networks beside the calling thread, kept for the process:
// a new thread's first pass is 5-15% slower (first AMX use, cold per-thread
// state) and starting threads per call cost more than a small network's pass.
class LanePool {
 public:
  static LanePool& instance() {
    static LanePool pool;
    return pool;
  }
  // Runs jobs[0] on the calling thread and the others on workers, job g with
  // shares[g] OpenMP threads; returns when all are done, rethrowing the first
  // exception.
  void run(const std::vector<std::function<void()>>& jobs, const std::vector<int>& shares) {
    std::lock_guard<std::mutex> one_run(run_mutex_);
    while (workers_.size() + 1 < jobs.size()) workers_.push_back(std::make_unique<Worker>());
    for (std::size_t g = 1; g < jobs.size(); ++g) workers_[g - 1]->start(jobs[g], shares[g]);
    std::exception_ptr first;
    {
      const int before = omp_get_max_threads();
      omp_set_num_threads(shares[0]);
      try {
        jobs[0]();
      } catch (...) {
        first = std::current_exception();
      }
      omp_set_num_threads(before);
    }
    for (std::size_t g = 1; g < jobs.size(); ++g) {
      auto e = workers_[g - 1]->wait();
      if (e && !first) first = e;
    }
    if (first) std::rethrow_exception(first);
  }

 private:
  class Worker {
   public:
    Worker() : thread_([this] { loop(); }) {}
    ~Worker() {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        stop_ = true;
      }
      cv_.notify_all();
      thread_.join();
    }
    void start(std::function<void()> job, int share) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        job_ = std::move(job);
        share_ = share;
        error_ = nullptr;
        busy_ = true;
      }
      cv_.notify_all();
    }
    std::exception_ptr wait() {
      std::unique_lock<std::mutex> lock(mutex_);
      cv_.wait(lock, [&] { return !busy_; });
      return error_;
    }

   private:
    void loop() {
      // LibTorch sets a thread's OpenMP threads on its first use; this
      // thread's own count is set after that.
      at::get_num_threads();
      torch::NoGradGuard ng;
      std::unique_lock<std::mutex> lock(mutex_);
      for (;;) {
        cv_.wait(lock, [&] { return busy_ || stop_; });
        if (stop_) return;
        auto job = std::move(job_);
        omp_set_num_threads(share_);
        lock.unlock();
        std::exception_ptr error;
        try {
          job();
        } catch (...) {
          error = std::current_exception();
        }
        lock.lock();
        error_ = error;
        busy_ = false;
        cv_.notify_all();
      }
    }
    std::mutex mutex_;
    std::condition_variable cv_;
    std::function<void()> job_;
    int share_ = 1;
    bool busy_ = false, stop_ = false;
    std::exception_ptr error_;
    std::thread thread_;  // last: started once the members above exist
  };
  std::mutex run_mutex_;
  std::vector<std::unique_ptr<Worker>> workers_;
};

}  // namespace
#endif

int auto_lanes(const std::vector<InferenceUNet>& nets) {
#ifdef HSURE_HAVE_DNNL
  const bool plans =
      !nets.empty() && std::all_of(nets.begin(), nets.end(), [](const InferenceUNet& n) { return n->uses_dnnl(); });
  return plans ? at::get_num_threads() : 1;
#else
  (void)nets;
  return 1;
#endif
}

namespace {

// Runs job(k) for k in [0, count) with up to `lanes` at the same time, the
// calling thread's OpenMP threads split between them (only the oneDNN plans
// and ATen's own operators follow a per-thread OpenMP thread count: the
// system libgomp that this build shares with LibTorch and oneDNN). Lanes
// take the next k as they finish one, not in fixed groups: passes vary by
// 5-10% on a shared machine and no lane waits for another. A remainder
// smaller than the lanes runs with the threads split among it (one: all of
// them). forward_concurrently and prepare_concurrently share it, so that
// each network is prepared on the thread count it runs with.
void in_lanes(std::size_t count, int lanes, const std::function<void(std::size_t)>& job) {
  lanes = std::max(1, std::min(lanes, static_cast<int>(count)));
#ifdef HSURE_HAVE_DNNL
  const int threads = at::get_num_threads();
  auto side_by_side = [&](std::size_t first, std::size_t n_jobs, int n) {
    std::atomic<std::size_t> next{first};
    std::vector<std::function<void()>> jobs;
    std::vector<int> shares;
    for (int g = 0; g < n; ++g) {
      shares.push_back(threads / n + (g < threads % n));
      jobs.push_back([&] {
        for (std::size_t k; (k = next++) < first + n_jobs;) job(k);
      });
    }
    LanePool::instance().run(jobs, shares);
  };
  if (lanes > 1) {
    const std::size_t full = count - count % lanes, rest = count - full;
    side_by_side(0, full, lanes);
    if (rest > 1) side_by_side(full, rest, static_cast<int>(rest));
    if (rest == 1) job(count - 1);
    return;
  }
#endif
  for (std::size_t k = 0; k < count; ++k) job(k);
}

int clamp_lanes(const std::vector<InferenceUNet>& nets, int lanes) {
  const int most = auto_lanes(nets);
  return std::max(1, std::min({lanes == 0 ? most : lanes, most, static_cast<int>(nets.size())}));
}

}  // namespace

std::vector<torch::Tensor> forward_concurrently(std::vector<InferenceUNet>& nets, const torch::Tensor& x, int lanes) {
  torch::NoGradGuard ng;
  std::vector<torch::Tensor> out(nets.size());
  in_lanes(nets.size(), clamp_lanes(nets, lanes), [&](std::size_t k) { out[k] = nets[k]->forward(x); });
  return out;
}

void prepare_concurrently(std::vector<InferenceUNet>& nets, const std::vector<int64_t>& shape, int lanes) {
  torch::NoGradGuard ng;
  lanes = clamp_lanes(nets, lanes);
  in_lanes(nets.size(), lanes, [&](std::size_t k) { nets[k]->prepare(shape, lanes); });
}

std::vector<InferenceUNet> fold_concurrently(std::vector<UNet>& trained, torch::ScalarType dtype) {
  torch::NoGradGuard ng;
  std::vector<InferenceUNet> nets(trained.size(), nullptr);
  const bool cpu =
      std::all_of(trained.begin(), trained.end(), [](UNet& n) { return n->parameters().front().device().is_cpu(); });
  // Folding is mostly first touches of new memory (page faults), which two
  // cores take in parallel; only where the lanes exist (the oneDNN build).
  const int lanes = cpu && DnnlUNet::available(dtype) ? at::get_num_threads() : 1;
  in_lanes(trained.size(), lanes, [&](std::size_t k) {
    trained[k]->eval();
    nets[k] = InferenceUNet(trained[k], dtype);
  });
  return nets;
}

}  // namespace hsure::model
