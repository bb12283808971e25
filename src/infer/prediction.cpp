#include "infer/prediction.h"

#include <filesystem>

#include "data/h5_maps.h"
#include "util/atomic_file.h"
#include "util/error.h"
#include "util/version.h"

namespace fs = std::filesystem;

namespace hsure::infer {

namespace {
const std::vector<std::string> kUncertaintyMaps = {"mu_n",       "mu_d",       "s2_data_n",  "s2_data_d", "s2_model_n",
                                                   "s2_model_d", "s2_total_n", "s2_total_d", "s2_phi"};
}

// NOLINTNEXTLINE(bugprone-exception-escape): H5File's destructor catches its own close errors.
struct PredictionWriter::Impl {
  std::string path;
  std::unique_ptr<AtomicOutput> out;  // declared before the file: removed after it is closed
  std::unique_ptr<H5::H5File> file;   // null once closed
  bool uncertainty = false;
  nlohmann::json attributes;
};

PredictionWriter::PredictionWriter(const std::string& path, int frames, int nf, cv::Size size, bool uncertainty,
                                   const nlohmann::json& attributes)
    : impl_(new Impl) {
  std::lock_guard<std::recursive_mutex> lock(data::h5_lock());
  check(frames > 0, "nothing to infer: no frame selected");
  impl_->path = path;
  impl_->uncertainty = uncertainty;
  impl_->attributes = attributes;
  impl_->out = std::make_unique<AtomicOutput>(path);
  H5::Exception::dontPrint();
  try {
    impl_->file = std::make_unique<H5::H5File>(impl_->out->tmp(), H5F_ACC_TRUNC, H5::FileCreatPropList::DEFAULT,
                                               data::strict_close());
    H5::H5File& f = *impl_->file;
    const hsize_t S = frames, F = nf, H = size.height, W = size.width;
    const auto f32 = H5::PredType::IEEE_F32LE;
    // Network outputs are noise-like floats that deflate barely shrinks and
    // would cost more time per frame than the networks: stored uncompressed.
    const bool z = false;
    if (uncertainty)
      for (const auto& m : kUncertaintyMaps) data::create_maps(f, "/" + m, f32, {S, F, H, W}, z);
    data::create_maps(f, "/phase_wrapped", f32, {S, F, H, W}, z);
    data::create_maps(f, "/phase_abs", f32, {S, F, H, W}, z);
    data::create_maps(f, "/fringe_order", H5::PredType::STD_I32LE, {S, F, H, W});
    data::create_maps(f, "/xyz", f32, {S, 3, H, W}, z);
    for (const char* m : {"/height_mm", "/s_height_mm", "/p_order_error"}) data::create_maps(f, m, f32, {S, H, W}, z);
    data::create_maps(f, "/mask_pred", H5::PredType::STD_U8LE, {S, H, W});
    H5::DSetCreatPropList plain;
    H5Pset_obj_track_times(plain.getId(), false);
    f.createDataSet("/scene_index", H5::PredType::STD_I32LE, H5::DataSpace(1, &S), plain);
  } catch (const H5::Exception& e) {
    throw Error("cannot create prediction file '" + path + "': " + e.getDetailMsg());
  }
}

PredictionWriter::~PredictionWriter() {
  std::lock_guard<std::recursive_mutex> lock(data::h5_lock());
  data::abandon(impl_->file);
}

void PredictionWriter::write(int row, int scene_index, const FrameResult& r) {
  std::lock_guard<std::recursive_mutex> lock(data::h5_lock());
  check(impl_->file != nullptr, "prediction file '" + impl_->path + "' is no longer open for writing");
  H5::H5File& f = *impl_->file;
  const auto f32 = H5::PredType::NATIVE_FLOAT;
  try {
    for (std::size_t i = 0; i < r.freq.size(); ++i) {
      const FrequencyMaps& m = r.freq[i];
      const int fi = static_cast<int>(i);
      if (impl_->uncertainty) {
        const std::vector<const cv::Mat*> maps = {&m.mu_n,       &m.mu_d,       &m.s2_data_n,
                                                  &m.s2_data_d,  &m.s2_model_n, &m.s2_model_d,
                                                  &m.s2_total_n, &m.s2_total_d, &m.s2_phi};
        for (std::size_t k = 0; k < maps.size(); ++k)
          data::write_slab(f.openDataSet("/" + kUncertaintyMaps[k]), row, fi, *maps[k], f32);
      }
      data::write_slab(f.openDataSet("/phase_wrapped"), row, fi, m.phase_wrapped, f32);
      data::write_slab(f.openDataSet("/phase_abs"), row, fi, r.phase_abs[i], f32);
      data::write_slab(f.openDataSet("/fringe_order"), row, fi, r.order[i], H5::PredType::NATIVE_INT32);
    }
    std::vector<cv::Mat> xyz;
    cv::split(r.xyz, xyz);
    for (int k = 0; k < 3; ++k) data::write_slab(f.openDataSet("/xyz"), row, k, xyz[k], f32);
    data::write_slab(f.openDataSet("/height_mm"), row, 0, r.height_mm, f32);
    const cv::Mat none(r.height_mm.size(), CV_32F, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
    data::write_slab(f.openDataSet("/s_height_mm"), row, 0, impl_->uncertainty ? r.s_height_mm : none, f32);
    data::write_slab(f.openDataSet("/p_order_error"), row, 0, impl_->uncertainty ? r.p_order_error : none, f32);
    data::write_slab(f.openDataSet("/mask_pred"), row, 0, r.mask_pred, H5::PredType::NATIVE_UINT8);
    data::write_element(f.openDataSet("/scene_index"), row, scene_index, H5::PredType::NATIVE_INT32);
  } catch (const H5::Exception& e) {
    throw Error("cannot write frame " + std::to_string(row) + " to '" + impl_->path + "': " + e.getDetailMsg() +
                " (is the disk full?)");
  }
}

void PredictionWriter::commit(const nlohmann::json& timings) {
  std::lock_guard<std::recursive_mutex> lock(data::h5_lock());
  check(impl_->file != nullptr, "prediction file already committed");
  nlohmann::json a = impl_->attributes;
  a["timings_s"] = timings;
  a["uncertainty"] = impl_->uncertainty;
  a["hsure_version"] = version();
  a["git_commit"] = git_commit();
  try {
    H5::Group root = impl_->file->openGroup("/");
    data::write_string_attr(root, "hsure_prediction", a.dump());
    data::write_string_attr(root, "hsure_version", version());
    data::write_string_attr(root, "git_commit", git_commit());
  } catch (const H5::Exception& e) {
    throw Error("cannot write '" + impl_->path + "': " + e.getDetailMsg() + " (is the disk full?)");
  }
  data::close_checked(impl_->file, impl_->path);
  impl_->out->commit();
}

struct PredictionReader::Impl {
  std::string path;
  H5::H5File file;
  nlohmann::json attributes;
  std::vector<int> scenes;
  cv::Size size;
  int frequencies = 0;
};

namespace {

// The keys the tools read back must have the types our writer gives them: a
// file from elsewhere that differs is refused once, here, not deep inside a
// consumer with a JSON library's message.
void check_attribute_types(const nlohmann::json& a, const std::string& path) {
  auto require = [&](bool ok, const std::string& key, const std::string& what) {
    check(ok, "'" + path + "': the hsure_prediction attribute's \"" + key + "\" must be " + what +
                  " (a damaged prediction file?)");
  };
  if (a.contains("dataset")) require(a["dataset"].is_string(), "dataset", "a path");
  if (a.contains("timings_s")) {
    const auto& t = a["timings_s"];
    require(t.is_object(), "timings_s", "an object of timings");
    for (const char* key : {"network", "ftp"})
      if (t.contains(key))
        require(t[key].is_number(), "timings_s", std::string("an object whose \"") + key + "\" is seconds");
  }
  if (a.contains("runs")) {
    const auto& r = a["runs"];
    require(r.is_array(), "runs", "a list of {\"dir\": path} objects");
    for (const auto& e : r)
      require(e.is_object() && e.contains("dir") && e["dir"].is_string(), "runs", "a list of {\"dir\": path} objects");
  }
}

}  // namespace

PredictionReader::PredictionReader(const std::string& path) : impl_(new Impl) {
  std::lock_guard<std::recursive_mutex> lock(data::h5_lock());
  impl_->path = path;
  check(fs::is_regular_file(path), "prediction file '" + path + "' does not exist");
  H5::Exception::dontPrint();
  try {
    check(H5::H5File::isHdf5(path), "'" + path + "' is not an HDF5 file");
    impl_->file = H5::H5File(path, H5F_ACC_RDONLY);
    const H5::Group root = impl_->file.openGroup("/");
    check(root.attrExists("hsure_prediction"), "'" + path + "' is not an hsure-infer prediction file");
    try {
      impl_->attributes = nlohmann::json::parse(data::read_string_attr(root, "hsure_prediction"));
    } catch (const nlohmann::json::exception&) {
      throw Error("'" + path + "': the hsure_prediction attribute is not JSON (a damaged prediction file)");
    }
    check(impl_->attributes.is_object(), "'" + path + "': the hsure_prediction attribute is not a JSON object");
    check_attribute_types(impl_->attributes, path);
    // Every map is checked against /height_mm and /phase_abs before anything
    // is read (docs/inference.md lists the layout).
    const H5::H5File& f = impl_->file;
    const std::vector<hsize_t> s = data::dims_of(f, path, "/scene_index", H5T_INTEGER);
    check(s.size() == 1 && s[0] > 0, "'" + path + "': /scene_index must list at least one scene");
    const std::vector<hsize_t> h = data::dims_of(f, path, "/height_mm", H5T_NO_CLASS);
    check(h.size() == 3 && h[0] == s[0] && h[1] > 0 && h[2] > 0,
          "'" + path + "': /height_mm must be [frames, height, width] with one frame per /scene_index entry");
    const std::vector<hsize_t> a = data::dims_of(f, path, "/phase_abs", H5T_NO_CLASS);
    check(a.size() == 4 && a[1] > 0, "'" + path + "': /phase_abs must be [frames, frequencies, height, width]");
    const hsize_t S = s[0], F = a[1], H = h[1], W = h[2];
    check(S <= data::kMaxScenes && H <= data::kMaxFrameSide && W <= data::kMaxFrameSide && F <= data::kMaxFrequencies,
          "'" + path + "': " + std::to_string(S) + " frames of " + std::to_string(F) + " frequencies at " +
              std::to_string(W) + " x " + std::to_string(H) + " px is beyond what is read (at most " +
              std::to_string(data::kMaxScenes) + " frames, " + std::to_string(data::kMaxFrequencies) +
              " frequencies, " + std::to_string(data::kMaxFrameSide) + " px a side)");
    const std::string per_frame = "[frames, height, width] of /height_mm",
                      per_freq = "[frames, frequencies, height, width] of /phase_abs and /height_mm";
    for (const char* m : {"/phase_abs", "/phase_wrapped"})
      data::check_shape(f, path, m, H5T_NO_CLASS, {S, F, H, W}, per_freq);
    data::check_shape(f, path, "/fringe_order", H5T_INTEGER, {S, F, H, W}, per_freq);
    data::check_shape(f, path, "/xyz", H5T_NO_CLASS, {S, 3, H, W}, "[frames, 3, height, width] of /height_mm");
    for (const char* m : {"/s_height_mm", "/p_order_error"})
      data::check_shape(f, path, m, H5T_NO_CLASS, {S, H, W}, per_frame);
    data::check_shape(f, path, "/mask_pred", H5T_INTEGER, {S, H, W}, per_frame);
    for (const auto& m : kUncertaintyMaps)
      if (f.nameExists("/" + m)) data::check_shape(f, path, "/" + m, H5T_NO_CLASS, {S, F, H, W}, per_freq);
    impl_->size = {static_cast<int>(W), static_cast<int>(H)};
    impl_->frequencies = static_cast<int>(F);
    impl_->scenes.resize(static_cast<std::size_t>(S));
    f.openDataSet("/scene_index").read(impl_->scenes.data(), H5::PredType::NATIVE_INT32);
  } catch (const H5::Exception& e) {
    throw Error("cannot read prediction file '" + path + "': " + e.getDetailMsg());
  }
}

PredictionReader::~PredictionReader() {
  std::lock_guard<std::recursive_mutex> lock(data::h5_lock());
  impl_.reset();
}

int PredictionReader::size() const { return static_cast<int>(impl_->scenes.size()); }
int PredictionReader::scene_index(int row) const { return impl_->scenes.at(static_cast<std::size_t>(row)); }
const nlohmann::json& PredictionReader::attributes() const { return impl_->attributes; }
cv::Size PredictionReader::frame_size() const { return impl_->size; }
int PredictionReader::frequencies() const { return impl_->frequencies; }
bool PredictionReader::has(const std::string& name) const {
  std::lock_guard<std::recursive_mutex> lock(data::h5_lock());
  return impl_->file.nameExists(name);
}

namespace {
// Reads one map of a prediction file; HDF5's errors become ours.
cv::Mat read_map(const H5::H5File& f, const std::string& path, const std::string& name, int row, int freq, int type,
                 const H5::PredType& mem, int frames, cv::Size size) {
  std::lock_guard<std::recursive_mutex> lock(data::h5_lock());
  try {
    return data::read_slab(f, path, name, row, freq, type, mem, frames, size);
  } catch (const H5::Exception& e) {
    throw Error("cannot read '" + name + "' of frame " + std::to_string(row) + " from '" + path +
                "': " + e.getDetailMsg());
  }
}
}  // namespace

cv::Mat PredictionReader::map(const std::string& name, int row, int freq) const {
  return read_map(impl_->file, impl_->path, name, row, freq, CV_32F, H5::PredType::NATIVE_FLOAT, size(), impl_->size);
}

cv::Mat PredictionReader::order(int row, int freq) const {
  return read_map(impl_->file, impl_->path, "/fringe_order", row, freq, CV_32S, H5::PredType::NATIVE_INT32, size(),
                  impl_->size);
}

cv::Mat PredictionReader::mask(int row) const {
  return read_map(impl_->file, impl_->path, "/mask_pred", row, -1, CV_8U, H5::PredType::NATIVE_UINT8, size(),
                  impl_->size);
}

}  // namespace hsure::infer
