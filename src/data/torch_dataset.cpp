#include "data/torch_dataset.h"

#include "util/error.h"

namespace hsure::data {

namespace {
torch::Tensor to_tensor(const cv::Mat& m, double scale = 1.0) {
  cv::Mat f;
  m.convertTo(f, CV_32F, scale);
  return torch::from_blob(f.data, {1, f.rows, f.cols}, torch::kFloat32).clone();
}
}  // namespace

FringeBatch collate(const std::vector<FringeExample>& examples) {
  check(!examples.empty(), "cannot collate an empty batch");
  std::vector<torch::Tensor> in, tg, mk;
  FringeBatch b;
  for (const auto& e : examples) {
    in.push_back(e.input);
    tg.push_back(e.target);
    mk.push_back(e.mask);
    b.scenes.push_back(e.scene);
  }
  b.input = torch::stack(in);
  b.target = torch::stack(tg);
  b.mask = torch::stack(mk);
  return b;
}

FringeDataset::FringeDataset(const std::string& path, const std::string& frequency, Split split)
    : reader_(std::make_shared<DatasetReader>(path)) {
  frequency_ = reader_->frequency_index(frequency);
  for (int i = 0; i < reader_->size(); ++i)
    if (reader_->split()[i] == split) scenes_.push_back(i);
  check(!scenes_.empty(), "dataset '" + path + "' has no scene in the requested split");
}

FringeExample FringeDataset::get(std::size_t index) {
  check(index < scenes_.size(), "dataset index " + std::to_string(index) + " out of range");
  const int s = scenes_[index];
  FringeExample e;
  e.scene = s;
  e.input = to_tensor(network_input(reader_->hfcf(s)));
  e.target = torch::cat(
      {to_tensor(reader_->map("/n_star", s, frequency_)), to_tensor(reader_->map("/d_star", s, frequency_))});
  e.mask = to_tensor(reader_->mask(s));
  return e;
}

}  // namespace hsure::data
