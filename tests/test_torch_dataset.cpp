#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <set>

#include "data/simulate.h"
#include "data/torch_dataset.h"
#include "scratch_dir.h"
#include "util/error.h"

using namespace hsure;
using namespace hsure::data;
namespace fs = std::filesystem;

namespace {
const fs::path kScratch = hsure::test::scratch_dir("hsure_test_torch_dataset");
std::string make_dataset() {
  const fs::path& d = kScratch;
  fs::create_directories(d);
  SimulateOptions o;
  o.out = (d / "ds.h5").string();
  o.progress = false;
  simulate(RigConfig::Load(HSURE_SOURCE_DIR "/configs/rigs/cpu-128.yaml"),
           SceneConfig::Load(HSURE_SOURCE_DIR "/configs/scenes/demo.yaml", {"count=10"}), o);
  return o.out;
}
}  // namespace

TEST(TorchDataset, ExamplesMatchTheFileAndWorkersSeeEverySceneOnce) {
  const std::string path = make_dataset();
  FringeDataset train(path, "mid", kTrain);
  ASSERT_EQ(*train.size(), 8u);
  const DatasetReader reader(path);
  const FringeExample e = train.get(2);
  ASSERT_EQ(e.input.sizes(), (std::vector<int64_t>{1, 128, 128}));
  ASSERT_EQ(e.target.sizes(), (std::vector<int64_t>{2, 128, 128}));
  const cv::Mat hfcf = reader.hfcf(static_cast<int>(e.scene));
  EXPECT_FLOAT_EQ(e.input[0][5][7].item<float>(), hfcf.at<uchar>(5, 7) / 255.0f);
  EXPECT_FLOAT_EQ(e.target[1][9][3].item<float>(), reader.map("/d_star", static_cast<int>(e.scene), 1).at<float>(9, 3));
  EXPECT_FLOAT_EQ(e.mask.sum().item<float>(),
                  static_cast<float>(cv::countNonZero(reader.mask(static_cast<int>(e.scene)))));

  auto loader = torch::data::make_data_loader(train, torch::data::samplers::RandomSampler(train.size().value()),
                                              torch::data::DataLoaderOptions().batch_size(3).workers(2));
  std::multiset<std::int64_t> seen;
  for (auto& batch : *loader) {
    const FringeBatch b = collate(batch);
    EXPECT_EQ(b.input.size(1), 1);
    for (std::size_t k = 0; k < b.scenes.size(); ++k) {
      seen.insert(b.scenes[k]);
      const cv::Mat n = reader.map("/n_star", static_cast<int>(b.scenes[k]), 1);
      EXPECT_FLOAT_EQ(b.target[k][0][64][64].item<float>(), n.at<float>(64, 64));
    }
  }
  EXPECT_EQ(seen, std::multiset<std::int64_t>(train.scenes().begin(), train.scenes().end()));
  EXPECT_THROW(FringeDataset(path, "ultra", kTrain), Error);
  EXPECT_EQ(*FringeDataset(path, "low", kTest).size(), 1u);
}
