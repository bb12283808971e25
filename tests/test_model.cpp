#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>
#include <tuple>

#include "model/inference_unet.h"
#include "model/precision.h"
#include "model/run_info.h"
#include "model/snapshot.h"
#include "model/unet.h"
#include "scratch_dir.h"
#include "util/error.h"

using namespace hsure::model;
namespace fs = std::filesystem;

namespace {
const fs::path kScratch = hsure::test::scratch_dir("hsure_test_model");
fs::path tmp(const std::string& name) {
  fs::create_directories(kScratch);
  return kScratch / name;
}

void save_case(const fs::path& path, const c10::impl::GenericDict& d) {
  const auto bytes = torch::pickle_save(d);
  std::ofstream(path, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}
}  // namespace

TEST(Model, ArticleNetworkHas31MParameters) {
  UNet net(UNetOptions().width(64).depth(4).out_channels(4));
  EXPECT_NEAR(static_cast<double>(net->num_parameters()), 31.0e6, 0.1e6);
  // The enhanced U-Net differs only in its head: 64 * 2 weights + 2 biases fewer.
  UNet base = make_network("unet", 64, 4, 0.1);
  EXPECT_EQ(net->num_parameters() - base->num_parameters(), 2 * 64 + 2);
  EXPECT_THROW(make_network("resnet", 8, 2, 0.1), hsure::Error);
}

TEST(Model, OurConvolutionIsTorchNnConv2dWithTheSameDrawsNamesAndOutputs) {
  for (const auto& [in, out, k, bias] :
       std::vector<std::tuple<int64_t, int64_t, int64_t, bool>>{{3, 5, 3, false}, {6, 4, 1, true}, {2, 7, 3, true}}) {
    // The same draws in the same order: the parameters and the generator's
    // state after them (the draw that follows) are equal.
    torch::manual_seed(7);
    torch::nn::Conv2d theirs(torch::nn::Conv2dOptions(in, out, k).padding(k / 2).bias(bias));
    const auto after_theirs = torch::rand({4});
    torch::manual_seed(7);
    Conv2d ours(in, out, k, bias, true);
    const auto after_ours = torch::rand({4});
    EXPECT_TRUE(torch::equal(after_theirs, after_ours));
    const auto a = theirs->named_parameters(), b = ours->named_parameters();
    ASSERT_EQ(a.keys(), b.keys());
    for (const auto& key : a.keys()) {
      EXPECT_TRUE(torch::equal(a[key], b[key])) << key;
      EXPECT_EQ(a[key].requires_grad(), b[key].requires_grad()) << key;
    }
    const auto x = torch::randn({2, in, 9, 11});
    EXPECT_TRUE(torch::equal(theirs->forward(x), ours->forward(x)));
  }
  // The upsampling draws as torch.nn.ConvTranspose2d(in, out, 2, stride=2).
  torch::manual_seed(8);
  torch::nn::ConvTranspose2d theirs(torch::nn::ConvTranspose2dOptions(6, 3, 2).stride(2));
  torch::manual_seed(8);
  Upsample ours(6, 3, UpsampleMode::Transposed);
  EXPECT_TRUE(torch::equal(theirs->weight, ours->weight));
  EXPECT_TRUE(torch::equal(theirs->bias, ours->bias));
}

TEST(Model, ASnapshotReadsIntoAnUndrawnNetworkAndComputesWhatItsNetworkComputed) {
  torch::manual_seed(3);
  UNet net = make_network("hsunet", 4, 2, 0.1);
  // Non-default BatchNorm statistics, so that buffers are read too.
  net->train();
  net->forward(torch::rand({2, 1, 16, 16}));
  net->eval();
  const auto path = tmp("undrawn.pt");
  save_snapshot(path.string(), net, {{"kind", "hsunet"}, {"width", 4}, {"depth", 2}, {"dropout", 0.1}});
  Snapshot s = load_snapshot(path.string());
  const auto x = torch::rand({1, 1, 16, 16});
  EXPECT_TRUE(torch::equal(net->forward(x), s.net->forward(x)));
  const auto a = net->named_parameters(), b = s.net->named_parameters();
  ASSERT_EQ(a.keys(), b.keys());
  for (const auto& key : a.keys()) EXPECT_TRUE(torch::equal(a[key], b[key])) << key;
  // Metadata that describe another network than the tensors: a clear error,
  // not a network whose pass fails later.
  const auto wrong = tmp("wrong_width.pt");
  save_snapshot(wrong.string(), net, {{"kind", "hsunet"}, {"width", 8}, {"depth", 2}, {"dropout", 0.1}});
  try {
    load_snapshot(wrong.string());
    ADD_FAILURE() << "a snapshot whose tensors disagree with its metadata was read";
  } catch (const hsure::Error& e) {
    EXPECT_NE(std::string(e.what()).find("not the network its metadata describe"), std::string::npos) << e.what();
  }
}

TEST(Model, PixelShuffleUpsamplingEqualsTheTransposedConvolution) {
  torch::manual_seed(1);
  UNet net(UNetOptions().width(4).depth(3));
  net->to(torch::kFloat64);
  net->eval();
  const auto x = torch::rand({2, 1, 24, 40}, torch::kFloat64);
  const auto a = net->forward(x);
  net->set_upsample(UpsampleMode::Transposed);
  const auto b = net->forward(x);
  EXPECT_LT((a - b).abs().max().item<double>(), 1e-12);
}

TEST(Model, AnyInputSizeIsPaddedAndCroppedBack) {
  UNet net(UNetOptions().width(2).depth(4));
  net->eval();
  for (auto hw : {std::pair<int, int>{17, 33}, {16, 16}, {5, 7}}) {
    const auto y = net->forward(torch::rand({1, 1, hw.first, hw.second}));
    EXPECT_EQ(y.sizes(), (std::vector<int64_t>{1, 4, hw.first, hw.second}));
  }
  EXPECT_THROW(net->forward(torch::rand({1, 2, 16, 16})), hsure::Error);
}

TEST(Model, ParityWithThePyTorchReferenceInTrainAndEvalMode) {
  for (auto mode : {UpsampleMode::PixelShuffle, UpsampleMode::Transposed}) {
    torch::manual_seed(7);
    UNet net(UNetOptions().width(4).depth(4).dropout(0.1).upsample(mode));
    // Non-trivial running statistics for eval mode.
    net->train();
    {
      torch::NoGradGuard ng;
      for (int i = 0; i < 3; ++i) net->forward(torch::rand({2, 1, 37, 45}));
    }
    const auto x = torch::rand({2, 1, 37, 45});
    const int64_t seed = 1234;
    // Saved before the train-mode pass below updates the running statistics.
    const fs::path weights = tmp("weights.pt"), case_file = tmp("case.pkl");
    torch::save(net, weights.string());
    net->eval();
    torch::Tensor eval_out, train_out;
    {
      torch::NoGradGuard ng;
      torch::manual_seed(seed);
      eval_out = net->forward(x);
      net->train();
      torch::manual_seed(seed);
      train_out = net->forward(x);
    }
    c10::impl::GenericDict d(c10::StringType::get(), c10::AnyType::get());
    d.insert("input", x);
    d.insert("eval", eval_out);
    d.insert("train", train_out);
    d.insert("width", int64_t(4));
    d.insert("depth", int64_t(4));
    d.insert("out_channels", int64_t(4));
    d.insert("dropout", 0.1);
    d.insert("seed", seed);
    d.insert("params64", UNet(UNetOptions().width(64))->num_parameters());
    save_case(case_file, d);
    const std::string cmd = HSURE_PYTHON " " HSURE_SOURCE_DIR "/tests/reference/check_parity.py " + weights.string() +
                            " " + case_file.string();
    EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd;
  }
}

TEST(Model, McDropoutVariesOnlyDropoutAndRestoresTheMode) {
  torch::manual_seed(3);
  UNet net(UNetOptions().width(4).depth(2).dropout(0.3));
  net->train();
  const auto bn_before = net->enc[0]->as<ConvBlockImpl>()->bn1->running_mean.clone();
  const auto r = mc_dropout_predict(net, torch::rand({1, 1, 16, 16}), 8);
  EXPECT_EQ(r.mean.sizes(), (std::vector<int64_t>{1, 4, 16, 16}));
  EXPECT_GT(r.variance.mean().item<double>(), 0.0);
  EXPECT_TRUE(torch::equal(bn_before, net->enc[0]->as<ConvBlockImpl>()->bn1->running_mean));
  EXPECT_TRUE(net->is_training());
  net->eval();
  UNet no_dropout(UNetOptions().width(4).depth(2).dropout(0.0));
  EXPECT_LT(mc_dropout_predict(no_dropout, torch::rand({1, 1, 16, 16}), 3).variance.max().item<double>(), 1e-12);
}

TEST(Model, LogVarianceBoundIsSmoothAndNearIdentityInside) {
  auto raw = torch::linspace(-40, 20, 601, torch::kFloat64).requires_grad_(true);
  const auto b = bound_log_variance(raw, -16.0, 2.0);
  EXPECT_GE(b.min().item<double>(), -16.0);
  EXPECT_LE(b.max().item<double>(), 2.0);
  const auto mid = bound_log_variance(torch::tensor({-7.0}, torch::kFloat64), -16.0, 2.0);
  EXPECT_NEAR(mid.item<double>(), -7.0, 1e-3);
  b.sum().backward();
  EXPECT_GT(raw.grad().min().item<double>(), 0.0);
}

TEST(Model, FoldedInferenceNetworkEqualsTheEvalModeNetwork) {
  torch::manual_seed(11);
  UNet net(UNetOptions().width(8).depth(3).dropout(0.1));
  net->train();
  {
    torch::NoGradGuard ng;
    for (int i = 0; i < 4; ++i) net->forward(torch::rand({2, 1, 40, 36}));  // running statistics
  }
  net->eval();
  const auto x = torch::rand({2, 1, 40, 36});
  torch::Tensor ref;
  {
    torch::NoGradGuard ng;
    ref = net->forward(x);
  }
  const double scale = ref.abs().max().item<double>();
  InferenceUNet fp32(net, torch::kFloat32);  // the float32 oneDNN plan where it runs
  EXPECT_LT((fp32->forward(x) - ref).abs().max().item<double>() / scale, 1e-5);
  // Both memory formats of the ATen path (the default depends on the CPU).
  for (bool channels_last : {false, true}) {
    InferenceUNet f(net, torch::kFloat32, false, channels_last);
    EXPECT_LT((f->forward(x) - ref).abs().max().item<double>() / scale, 1e-5) << channels_last;
  }
  InferenceUNet bf16(net, torch::kBFloat16);
  const auto y = bf16->forward(x);
  EXPECT_EQ(y.scalar_type(), torch::kFloat32);
  // bf16 keeps 8 bits of mantissa: about 0.4% per rounding, a few percent through the network.
  EXPECT_LT((y - ref).abs().max().item<double>() / scale, 0.05);
  EXPECT_LT((y - ref).abs().mean().item<double>() / ref.abs().mean().item<double>(), 0.01);
  // The oneDNN plan computes what ATen computes (DnnlPlanComputesWhatAtenComputes bounds it closer).
  InferenceUNet bf16_aten(net, torch::kBFloat16, false);
  EXPECT_LT((bf16_aten->forward(x) - y).abs().max().item<double>() / scale, 1e-2);
}

TEST(Model, DnnlPlanComputesWhatAtenComputes) {
  if (!DnnlUNet::available()) GTEST_SKIP() << "no oneDNN bf16 plan on this build or CPU";
  torch::manual_seed(5);
  UNet net_a(UNetOptions().width(8).depth(3)), net_b(UNetOptions().width(8).depth(3));
  for (auto* net : {&net_a, &net_b}) {
    (*net)->train();
    torch::NoGradGuard ng;
    for (int i = 0; i < 3; ++i) (*net)->forward(torch::rand({2, 1, 32, 32}));
    (*net)->eval();
  }
  InferenceUNet fast_a(net_a, torch::kBFloat16), fast_b(net_b, torch::kBFloat16);
  InferenceUNet aten_a(net_a, torch::kBFloat16, false), fp32_a(net_a, torch::kFloat32);
  ASSERT_TRUE(fast_a->uses_dnnl());
  ASSERT_FALSE(aten_a->uses_dnnl());
  // Batches, and sizes the network pads to a multiple of 8.
  for (const auto& shape : std::vector<std::array<int64_t, 3>>{{1, 32, 32}, {3, 24, 40}, {2, 37, 29}}) {
    const auto x = torch::rand({shape[0], 1, shape[1], shape[2]});
    const auto y = fast_a->forward(x), ref = fp32_a->forward(x), aten = aten_a->forward(x);
    ASSERT_EQ(y.sizes(), ref.sizes());
    EXPECT_TRUE(y.is_contiguous());
    const double scale = ref.abs().max().item<double>();
    // Both bf16 paths round the same activations; they differ only in where
    // the roundings fall (the decoder convolution split and merged with the
    // upsampling, the float32 head).
    // Measured: 0.4% against ATen's bf16, 0.3% against fp32 (ATen's bf16: 0.6%).
    EXPECT_LT((y - aten).abs().max().item<double>() / scale, 0.01);
    EXPECT_LT((y - ref).abs().max().item<double>() / scale, 0.01);
    EXPECT_LT((y - ref).abs().mean().item<double>() / ref.abs().mean().item<double>(), 0.005);
    EXPECT_TRUE(torch::equal(fast_a->forward(x), y)) << "a cached plan gives the same result";
  }
  // Two networks of one shape share a pool of activation buffers: interleaved
  // and concurrent calls still give each network its own result.
  const auto x = torch::rand({2, 1, 32, 32});
  const auto ya = fast_a->forward(x), yb = fast_b->forward(x);
  EXPECT_GT((ya - yb).abs().max().item<double>(), 1e-3);
  torch::Tensor ta, tb;
  std::thread first([&] {
    for (int i = 0; i < 5; ++i) ta = fast_a->forward(x);
  });
  std::thread second([&] {
    for (int i = 0; i < 5; ++i) tb = fast_b->forward(x);
  });
  first.join();
  second.join();
  EXPECT_TRUE(torch::equal(ta, ya));
  EXPECT_TRUE(torch::equal(tb, yb));
  // A 2-channel network of the same widths shares those buffers too (both
  // read 2 channels, the 1-channel networks' second one zero padding): its
  // second channel, here NaN, must not leak into the 1-channel networks'
  // input (their padded weights are zero, but 0 x NaN is NaN).
  UNet two(UNetOptions().width(8).depth(3).in_channels(2));
  two->eval();
  InferenceUNet fast_two(two, torch::kBFloat16);
  fast_two->forward(torch::cat({torch::rand({2, 1, 32, 32}), torch::full({2, 1, 32, 32}, NAN)}, 1));
  EXPECT_TRUE(torch::equal(fast_a->forward(x), ya));
  EXPECT_THROW(DnnlUNet(FoldedUNetWeights{}), hsure::Error);
}

// The plan rewrites the network: the decoder's concatenation as two
// convolutions summed, the upsampling merged into the decoder convolution
// as four 2x2 sub-pixel convolutions, their bias corrected at the border.
// Against the float64 network of the same weights, with an upsampling bias
// that differs per sub-pixel (InferenceUNet's repeats one) and images small
// enough that most pixels of the deep levels are border pixels.
// Both plans: bf16 (NHWC) and float32 (oneDNN's channel blocks), whose
// interleaving and pooling run on blocks of channels.
class DnnlPlan : public ::testing::TestWithParam<torch::ScalarType> {};

TEST_P(DnnlPlan, EqualsTheFloat64NetworkOfItsWeights) {
  const auto type = GetParam();
  const bool bf16 = type == torch::kBFloat16;
  if (!DnnlUNet::available(type)) GTEST_SKIP() << "no oneDNN plan of this type on this build or CPU";
  torch::manual_seed(21);
  namespace F = torch::nn::functional;
  // Values bf16 holds exactly, so that both sides use the same weights.
  auto conv = [](int64_t out, int64_t in, int64_t k, double bias = 0.1) {
    const double bound = 1.0 / std::sqrt(static_cast<double>(in * k * k));
    return FoldedConv{((torch::rand({out, in, k, k}) * 2 - 1) * bound).to(torch::kBFloat16).to(torch::kFloat32),
                      ((torch::rand({out}) * 2 - 1) * bias).to(torch::kBFloat16).to(torch::kFloat32)};
  };
  // Width 16: whole channel blocks on AVX2 (8) and AVX-512 (16).
  const int64_t in = 8, depth = 2, width = 16, out = 4;
  FoldedUNetWeights weights;
  int64_t c = in;
  for (int64_t k = 0; k < depth; ++k) {
    weights.enc.push_back({conv(width << k, c, 3), conv(width << k, width << k, 3)});
    c = width << k;
  }
  weights.bottleneck = {conv(width << depth, c, 3), conv(width << depth, width << depth, 3)};
  c = width << depth;
  for (int64_t j = 0; j < depth; ++j) {
    const int64_t w = width << (depth - 1 - j);
    weights.up.push_back(conv(4 * w, c, 1, 1.0));
    weights.dec.push_back({conv(w, 2 * w, 3), conv(w, w, 3)});
    c = w;
  }
  weights.head = conv(out, c, 1);
  auto d = [](const FoldedConv& f) { return std::make_pair(f.w.to(torch::kFloat64), f.b.to(torch::kFloat64)); };
  auto relu_conv = [&](const torch::Tensor& x, const FoldedConv& f) {
    const auto [w, b] = d(f);
    return torch::relu(torch::conv2d(x, w, b, 1, w.size(2) / 2));
  };
  auto reference = [&](const torch::Tensor& x) {
    std::vector<torch::Tensor> skips;
    auto y = x.to(torch::kFloat64);
    for (const auto& b : weights.enc) {
      y = relu_conv(relu_conv(y, b[0]), b[1]);
      skips.push_back(y);
      y = F::max_pool2d(y, F::MaxPool2dFuncOptions(2));
    }
    y = relu_conv(relu_conv(y, weights.bottleneck[0]), weights.bottleneck[1]);
    for (int64_t j = 0; j < depth; ++j) {
      const auto [w, b] = d(weights.up[j]);  // channel o * 4 + dy * 2 + dx, pixel_shuffle's order
      y = torch::pixel_shuffle(torch::conv2d(y, w, b), 2);
      y = relu_conv(relu_conv(torch::cat({skips[depth - 1 - j], y}, 1), weights.dec[j][0]), weights.dec[j][1]);
    }
    const auto [w, b] = d(weights.head);
    return torch::conv2d(y, w, b);
  };
  // The decoder stages merged (the 2x2 sub-pixel convolutions) and not
  // (the upsampling's 1x1 convolution, then the 3x3 one), and auto, which
  // for float32 merges by size (here: the larger images' shallow stage).
  for (const auto merge : {SubPixelMerge::kAlways, SubPixelMerge::kNever, SubPixelMerge::kAuto}) {
    const DnnlUNet plan(weights, type, merge);
    for (const auto& shape : std::vector<std::array<int64_t, 3>>{{2, 16, 16}, {1, 8, 20}, {1, 4, 4}}) {
      const auto x = torch::rand({shape[0], in, shape[1], shape[2]});
      const auto y = plan.forward(x), ref = reference(x);
      ASSERT_TRUE(y.defined());
      ASSERT_EQ(y.sizes(), ref.sizes());
      const double scale = ref.abs().max().item<double>();
      // bf16 activations: a few roundings of 0.4% each. Measured: 0.3% at
      // most, 0.1% mean; without the border corrections 37%, with one bias
      // for all sub-pixels 29%. float32: sums in another order only.
      EXPECT_LT((y - ref).abs().max().item<double>() / scale, bf16 ? 0.01 : 1e-5)
          << shape[1] << " x " << shape[2] << ", merge " << static_cast<int>(merge);
      EXPECT_LT((y - ref).abs().mean().item<double>() / ref.abs().mean().item<double>(), bf16 ? 0.005 : 1e-6);
    }
  }
}

// The float32 plan computes what ATen's float32 path computes, for batches
// and sizes the network pads; a network whose widths are not whole channel
// blocks runs on ATen.
TEST(Model, Float32PlanComputesWhatAtenComputes) {
  if (!DnnlUNet::available(torch::kFloat32)) GTEST_SKIP() << "no oneDNN float32 plan on this build";
  torch::manual_seed(6);
  for (int64_t width : {16, 4}) {
    UNet net(UNetOptions().width(width).depth(3));
    net->train();
    {
      torch::NoGradGuard ng;
      for (int i = 0; i < 3; ++i) net->forward(torch::rand({2, 1, 32, 32}));
    }
    net->eval();
    InferenceUNet plan(net, torch::kFloat32), aten(net, torch::kFloat32, false);
    ASSERT_EQ(plan->uses_dnnl(), width == 16);
    ASSERT_FALSE(aten->uses_dnnl());
    for (const auto& shape : std::vector<std::array<int64_t, 3>>{{1, 32, 32}, {3, 24, 40}, {2, 37, 29}}) {
      const auto x = torch::rand({shape[0], 1, shape[1], shape[2]});
      const auto y = plan->forward(x), ref = aten->forward(x);
      ASSERT_EQ(y.sizes(), ref.sizes());
      EXPECT_TRUE(y.is_contiguous());
      EXPECT_LT((y - ref).abs().max().item<double>() / ref.abs().max().item<double>(), 1e-5) << width;
      EXPECT_TRUE(torch::equal(plan->forward(x), y)) << "a cached plan gives the same result";
    }
  }
}

TEST_P(DnnlPlan, NetworksSideBySideComputeWhatTheyComputeOneAfterAnother) {
  const auto type = GetParam();
  if (!DnnlUNet::available(type)) GTEST_SKIP() << "no oneDNN plan of this type on this build or CPU";
  const int64_t width = type == torch::kBFloat16 ? 8 : 16;  // float32: whole channel blocks
  const int threads = at::get_num_threads();
  torch::set_num_threads(2);
  torch::manual_seed(8);
  // Five networks: two pairs side by side, the fifth alone with both threads.
  std::vector<InferenceUNet> nets;
  std::vector<torch::Tensor> alone;
  const auto x = torch::rand({2, 1, 32, 24});
  for (int i = 0; i < 5; ++i) {
    UNet net(UNetOptions().width(width).depth(3));
    net->eval();
    nets.emplace_back(net, type);
    alone.push_back(nets.back()->forward(x));
  }
  ASSERT_EQ(auto_lanes(nets), 2);
  for (int lanes : {1, 2}) {
    for (int repeat = 0; repeat < 2; ++repeat) {  // the second with the lanes' plans cached
      const auto together = forward_concurrently(nets, x, lanes);
      ASSERT_EQ(together.size(), nets.size());
      for (std::size_t i = 0; i < nets.size(); ++i) {
        // One thread instead of two changes only oneDNN's work split, not
        // the order of any sum: the same bits.
        EXPECT_TRUE(torch::equal(together[i], alone[i])) << "network " << i << ", " << lanes << " lanes";
      }
    }
  }
  // A failing network's exception reaches the caller, and the lanes still work after it.
  EXPECT_THROW(forward_concurrently(nets, torch::rand({2, 3, 32, 24}), 2), hsure::Error);
  EXPECT_TRUE(torch::equal(forward_concurrently(nets, x, 2)[3], alone[3]));
  // Networks on ATen's kernels run one after another.
  UNet net(UNetOptions().width(8).depth(3));
  net->eval();
  std::vector<InferenceUNet> fp32{InferenceUNet(net, torch::kFloat32, false),
                                  InferenceUNet(net, torch::kFloat32, false)};
  EXPECT_EQ(auto_lanes(fp32), 1);
  EXPECT_TRUE(torch::equal(forward_concurrently(fp32, x, 2)[1], fp32[1]->forward(x)));
  torch::set_num_threads(threads);
}

TEST_P(DnnlPlan, FoldedAndPreparedConcurrentlyComputeWhatFoldedAloneComputes) {
  const auto type = GetParam();
  if (!DnnlUNet::available(type)) GTEST_SKIP() << "no oneDNN plan of this type on this build or CPU";
  const int64_t width = type == torch::kBFloat16 ? 8 : 16;
  const int threads = at::get_num_threads();
  torch::set_num_threads(2);
  torch::manual_seed(9);
  std::vector<UNet> trained;
  for (int i = 0; i < 5; ++i) {
    trained.emplace_back(UNetOptions().width(width).depth(3));
    // Not yet in eval mode: folding must use the running statistics anyway.
    for (auto& b : trained.back()->buffers())
      if (b.is_floating_point()) b.uniform_(0.5, 1.5);
  }
  // A shape whose width is not a multiple of 2^depth (padded like forward's).
  const auto x = torch::rand({2, 1, 32, 20});
  auto together = fold_concurrently(trained, type);
  ASSERT_EQ(together.size(), trained.size());
  prepare_concurrently(together, {2, 1, 32, 20}, 2);
  const auto outs = forward_concurrently(together, x, 2);
  for (std::size_t i = 0; i < trained.size(); ++i) {
    EXPECT_FALSE(trained[i]->is_training());
    InferenceUNet alone(trained[i], type);
    ASSERT_TRUE(alone->uses_dnnl());
    const auto a = alone->named_buffers(), b = together[i]->named_buffers();
    ASSERT_EQ(a.size(), b.size());
    for (const auto& item : a) EXPECT_TRUE(torch::equal(item.value(), b[item.key()])) << item.key();
  }
  // Prepared and unprepared networks side by side give the same bits.
  std::vector<InferenceUNet> fresh;
  for (auto& t : trained) fresh.emplace_back(t, type);
  const auto unprepared = forward_concurrently(fresh, x, 2);
  for (std::size_t i = 0; i < trained.size(); ++i) EXPECT_TRUE(torch::equal(outs[i], unprepared[i])) << i;
  EXPECT_THROW(prepare_concurrently(together, {2, 1, 32}, 2), hsure::Error);
  torch::set_num_threads(threads);
}

INSTANTIATE_TEST_SUITE_P(Model, DnnlPlan, ::testing::Values(torch::kBFloat16, torch::kFloat32),
                         [](const auto& info) { return info.param == torch::kBFloat16 ? "Bf16" : "Float32"; });

TEST(Precision, AutoIsBf16OnlyWhereTheCpuHasNativeBf16) {
  // The CPU's flags read here as whole words, independently of the substring search.
  std::ifstream in("/proc/cpuinfo");
  bool native = false;
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("flags", 0) != 0) continue;
    std::istringstream words(line);
    for (std::string w; words >> w;) native = native || w == "avx512_bf16" || w == "amx_bf16";
    break;
  }
  EXPECT_EQ(cpu_has_native_bf16(), native);
  EXPECT_EQ(resolve_precision("auto", torch::kCPU), native ? Precision::Bf16 : Precision::Fp32);
  EXPECT_EQ(resolve_precision("auto", torch::kCUDA), Precision::Fp16);
  EXPECT_EQ(resolve_precision("bf16", torch::kCPU), Precision::Bf16);
  EXPECT_EQ(resolve_precision("fp32", torch::kCUDA), Precision::Fp32);
  EXPECT_EQ(emulated_bf16(Precision::Bf16, torch::kCPU), !native);
  EXPECT_FALSE(emulated_bf16(Precision::Bf16, torch::kCUDA));
  EXPECT_FALSE(emulated_bf16(Precision::Fp32, torch::kCPU));
  EXPECT_THROW(resolve_precision("fp64", torch::kCPU), hsure::Error);
  bool avx512 = false;
  std::ifstream again("/proc/cpuinfo");
  for (std::string line; std::getline(again, line);) {
    if (line.rfind("flags", 0) != 0) continue;
    std::istringstream words(line);
    for (std::string w; words >> w;) avx512 = avx512 || w == "avx512f";
    break;
  }
  EXPECT_EQ(cpu_has_avx512(), avx512);
}

TEST(RunInfo, EveryKeyRoundTripsAndMissingOrMistypedKeysAreNamed) {
  RunInfo r;
  r.frequency = "mid";
  r.dataset = "/data/d.h5";
  r.device = "cpu";
  r.launcher = "torchrun";
  r.threads = 3;
  r.kind = "unet";
  r.width = 24;
  r.depth = 3;
  r.dropout = 0.25;
  r.logvar_min = -12;
  r.logvar_max = 1.5;
  r.input_size = {96, 128};
  r.world_size = 2;
  r.accumulation = 4;
  r.precision = "bf16";
  r.hsure_version = "9.9";
  r.git_commit = "abc";
  r.status = "early_stopped";
  r.snapshots = {"snapshots/epoch_0003.pt", "snapshots/epoch_0006.pt"};
  r.best_epoch = 5;
  r.epochs_run = 7;
  r.best_val = 0.125;
  const auto j = r.to_json();
  EXPECT_EQ(RunInfo::from_json(j, "x").to_json(), j);
  // Every key is read: putting a default value under it changes what is read.
  const nlohmann::json defaults = RunInfo().to_json();
  for (const auto& [key, value] : defaults.items()) {
    if (key == "input_size") continue;  // an empty size is refused, below
    auto changed = j;
    changed[key] = value;
    if (value != j[key]) {
      EXPECT_NE(RunInfo::from_json(changed, "x").to_json(), j) << key << " is not read";
    }
  }
  r.best_val.reset();
  EXPECT_TRUE(RunInfo::from_json(r.to_json(), "x").to_json()["best_val"].is_null());
  auto missing = j;
  missing.erase("snapshots");
  try {
    RunInfo::from_json(missing, "runs/a/run.json");
    ADD_FAILURE() << "a run.json without snapshots was accepted";
  } catch (const hsure::Error& e) {
    EXPECT_NE(std::string(e.what()).find("'snapshots'"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("runs/a/run.json"), std::string::npos) << e.what();
  }
  auto mistyped = j;
  mistyped["width"] = "wide";
  EXPECT_THROW(RunInfo::from_json(mistyped, "x"), hsure::Error);
  auto sizeless = j;
  sizeless["input_size"] = nlohmann::json::array();
  EXPECT_THROW(RunInfo::from_json(sizeless, "x"), hsure::Error);
  // Runs written before a key existed still read (precision: empty).
  auto older = j;
  older.erase("precision");
  EXPECT_EQ(RunInfo::from_json(older, "x").precision, "");
}
