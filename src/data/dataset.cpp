#include "data/dataset.h"

#include <algorithm>
#include <filesystem>
#include <mutex>
#include <numeric>
#include <random>
#include <sstream>

#include "data/h5_maps.h"
#include "util/atomic_file.h"
#include "util/error.h"
#include "util/version.h"

namespace hsure::data {

namespace {
const std::vector<std::string> kFreqMaps = {"n_star", "d_star", "modulation", "phase_psp"};
}  // namespace

std::vector<std::uint8_t> make_split(int n, std::uint64_t seed) {
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::mt19937_64 rng(seed ^ 0x5b117ULL);
  for (int i = n - 1; i > 0; --i) std::swap(order[i], order[std::uniform_int_distribution<int>(0, i)(rng)]);
  const int n_train = static_cast<int>(std::lround(0.8 * n)), n_val = static_cast<int>(std::lround(0.1 * n));
  std::vector<std::uint8_t> split(n, kTest);
  for (int k = 0; k < n; ++k) split[order[k]] = k < n_train ? kTrain : k < n_train + n_val ? kVal : kTest;
  return split;
}

std::pair<int, int> shard_range(int n, int index, int count) {
  check(count >= 1 && index >= 0 && index < count,
        "shard " + std::to_string(index) + "/" + std::to_string(count) + " is not valid: use I/N with 0 <= I < N");
  check(count <= n, "cannot cut " + std::to_string(n) + " scenes into " + std::to_string(count) +
                        " shards: some would be empty; use at most " + std::to_string(n) + " shards");
  const auto begin = static_cast<int>(static_cast<long long>(n) * index / count);
  const auto end = static_cast<int>(static_cast<long long>(n) * (index + 1) / count);
  return {begin, end};
}

struct DatasetWriter::Impl {
  std::string path;
  std::unique_ptr<AtomicOutput> out;  // declared before the file: removed after it is closed
  DatasetInfo info;
  std::unique_ptr<H5::H5File> file;  // null once closed
};

DatasetWriter::DatasetWriter(const std::string& path, const DatasetInfo& info) : impl_(new Impl) {
  std::lock_guard<std::recursive_mutex> lock(h5_lock());
  check(info.num_scenes > 0 && info.size.area() > 0, "a dataset needs at least one scene of a positive size");
  impl_->path = path;
  impl_->info = info;
  impl_->out = std::make_unique<AtomicOutput>(path);
  H5::Exception::dontPrint();
  try {
    impl_->file =
        std::make_unique<H5::H5File>(impl_->out->tmp(), H5F_ACC_TRUNC, H5::FileCreatPropList::DEFAULT, strict_close());
    H5::H5File& f = *impl_->file;
    const hsize_t S = info.num_scenes, F = info.fringes.num_frequencies(), H = info.size.height, W = info.size.width;
    auto create = [&](const std::string& name, const H5::PredType& type, const std::vector<hsize_t>& dims) {
      create_maps(f, name, type, dims);
    };
    create("/hfcf", H5::PredType::STD_U8LE, {S, H, W});
    create("/mask", H5::PredType::STD_U8LE, {S, H, W});
    for (const auto& m : kFreqMaps) create("/" + m, H5::PredType::IEEE_F32LE, {S, F, H, W});
    create("/height_psp_mm", H5::PredType::IEEE_F32LE, {S, H, W});
    if (info.has_truth) {
      const hid_t gcpl = H5Pcreate(H5P_GROUP_CREATE);
      H5Pset_obj_track_times(gcpl, false);
      H5Gclose(H5Gcreate2(f.getId(), "/truth", H5P_DEFAULT, gcpl, H5P_DEFAULT));
      H5Pclose(gcpl);
      create("/truth/phase", H5::PredType::IEEE_F32LE, {S, F, H, W});
      create("/truth/projector_coord", H5::PredType::IEEE_F32LE, {S, H, W});
      create("/truth/height_mm", H5::PredType::IEEE_F32LE, {S, H, W});
      create("/truth/object_id", H5::PredType::STD_U8LE, {S, H, W});
      create("/truth/shadow", H5::PredType::STD_U8LE, {S, H, W});
    }
    H5::DSetCreatPropList plain;
    H5Pset_obj_track_times(plain.getId(), false);
    f.createDataSet("/split", H5::PredType::STD_U8LE, H5::DataSpace(1, &S), plain);
    f.createDataSet("/seed", H5::PredType::STD_U64LE, H5::DataSpace(1, &S), plain);
    f.createDataSet("/scene_json", H5::StrType(H5::PredType::C_S1, H5T_VARIABLE), H5::DataSpace(1, &S), plain);

    H5::Group root = f.openGroup("/");
    write_string_attr(root, "kind", info.kind);
    write_string_attr(root, "generator_version", info.generator_version);
    write_string_attr(root, "hsure_version", version());
    write_string_attr(root, "git_commit", git_commit());
    write_string_attr(root, "rig_yaml", info.rig_yaml);
    write_string_attr(root, "calibration_yaml", info.calibration_yaml);
    write_string_attr(root, "scene_config_yaml", info.scene_config_yaml);
    std::string names;
    for (std::size_t i = 0; i < F; ++i) names += (i ? "," : "") + fpp::FringeSet::frequency_name(i, F);
    write_string_attr(root, "frequency_names", names);
    write_string_attr(root, "phase_axis", fpp::to_string(info.fringes.axis));
    write_string_attr(root, "unwrapping", fpp::to_string(info.fringes.unwrapping));
    write_array_attr(root, "fringe_counts", info.fringes.fringe_counts, H5::PredType::NATIVE_DOUBLE);
    write_array_attr(root, "carrier_periods_px", info.fringes.carrier_periods_px, H5::PredType::NATIVE_DOUBLE);
    write_array_attr(root, "psp_steps", info.fringes.psp_steps, H5::PredType::NATIVE_INT);
    write_array_attr(root, "projector_size",
                     std::vector<int>{info.fringes.projector_width, info.fringes.projector_height},
                     H5::PredType::NATIVE_INT);
    write_scalar_attr(root, "fringe_a", info.fringes.a);
    write_scalar_attr(root, "fringe_b", info.fringes.b);
    write_string_attr(root, "normalisation",
                      "n_star = 2 N / (M full_scale), d_star = 2 D / (M full_scale), modulation = B / full_scale, "
                      "hfcf = 8-bit input (divide by 255 for the network)");
    write_scalar_attr(root, "full_scale", info.labels.full_scale);
    write_scalar_attr(root, "amplitude_threshold", info.labels.amplitude_threshold);
    write_array_attr(root, "valid_height_mm", std::vector<double>{info.labels.min_height_mm, info.labels.max_height_mm},
                     H5::PredType::NATIVE_DOUBLE);
    write_array_attr(root, "sequence_frames", std::vector<int>{info.sequence_frames}, H5::PredType::NATIVE_INT);
    write_array_attr(root, "seed", std::vector<std::uint64_t>{info.seed}, H5::PredType::NATIVE_UINT64);
    write_string_attr(root, "split_codes", "0 = train, 1 = val, 2 = test");
    if (info.shard_count > 1)
      write_array_attr(root, "shard",
                       std::vector<int>{info.shard_index, info.shard_count, info.first_scene, info.total_scenes},
                       H5::PredType::NATIVE_INT);
  } catch (const H5::Exception& e) {
    throw Error("cannot create dataset '" + path + "': " + e.getDetailMsg());
  }
}

DatasetWriter::~DatasetWriter() {
  std::lock_guard<std::recursive_mutex> lock(h5_lock());
  abandon(impl_->file);
}

void DatasetWriter::write(int index, const SceneLabels& L, const GroundTruth* truth, std::uint64_t seed,
                          std::uint8_t split, const std::string& scene_json) {
  std::lock_guard<std::recursive_mutex> lock(h5_lock());
  check(index >= 0 && index < impl_->info.num_scenes, "scene index out of range");
  check(impl_->file != nullptr, "dataset '" + impl_->path + "' is no longer open for writing");
  H5::H5File& f = *impl_->file;
  try {
    const auto f32 = H5::PredType::NATIVE_FLOAT, u8 = H5::PredType::NATIVE_UINT8;
    write_slab(f.openDataSet("/hfcf"), index, 0, L.hfcf, u8);
    write_slab(f.openDataSet("/mask"), index, 0, L.mask, u8);
    const std::vector<const std::vector<cv::Mat>*> per_freq = {&L.n_star, &L.d_star, &L.modulation, &L.phase_psp};
    for (std::size_t k = 0; k < kFreqMaps.size(); ++k)
      for (std::size_t i = 0; i < per_freq[k]->size(); ++i)
        write_slab(f.openDataSet("/" + kFreqMaps[k]), index, static_cast<int>(i), (*per_freq[k])[i], f32);
    write_slab(f.openDataSet("/height_psp_mm"), index, 0, L.height_psp_mm, f32);
    if (impl_->info.has_truth) {
      HSURE_CHECK(truth != nullptr, "a simulated dataset needs the ground truth");
      for (std::size_t i = 0; i < truth->phase.size(); ++i)
        write_slab(f.openDataSet("/truth/phase"), index, static_cast<int>(i), truth->phase[i], f32);
      write_slab(f.openDataSet("/truth/projector_coord"), index, 0, truth->projector_coord, f32);
      write_slab(f.openDataSet("/truth/height_mm"), index, 0, truth->height_mm, f32);
      write_slab(f.openDataSet("/truth/object_id"), index, 0, truth->object_id, u8);
      write_slab(f.openDataSet("/truth/shadow"), index, 0, truth->shadow, u8);
    }
    write_element(f.openDataSet("/split"), index, split, H5::PredType::NATIVE_UINT8);
    write_element(f.openDataSet("/seed"), index, seed, H5::PredType::NATIVE_UINT64);
    const char* js = scene_json.c_str();
    write_element(f.openDataSet("/scene_json"), index, js, H5::StrType(H5::PredType::C_S1, H5T_VARIABLE));
  } catch (const H5::Exception& e) {
    throw Error("cannot write scene " + std::to_string(index) + " to '" + impl_->path + "': " + e.getDetailMsg() +
                " (is the disk full?)");
  }
}

void DatasetWriter::commit() {
  std::lock_guard<std::recursive_mutex> lock(h5_lock());
  check(impl_->file != nullptr, "dataset already committed");
  close_checked(impl_->file, impl_->path);
  impl_->out->commit();
}

struct DatasetReader::Impl {
  std::string path;
  H5::H5File file;
  DatasetInfo info;
  std::vector<std::uint8_t> split;
};

cv::Mat network_input(const cv::Mat& hfcf_u8) {
  check(hfcf_u8.type() == CV_8UC1, "network_input expects an 8-bit single-channel HFCF frame");
  cv::Mat f;
  hfcf_u8.convertTo(f, CV_32F, 1.0 / 255.0);
  return f;
}

DatasetReader::DatasetReader(const std::string& path) : impl_(new Impl) {
  std::lock_guard<std::recursive_mutex> lock(h5_lock());
  impl_->path = path;
  check(std::filesystem::is_regular_file(path), "dataset '" + path + "' does not exist");
  H5::Exception::dontPrint();
  try {
    check(H5::H5File::isHdf5(path), "'" + path + "' is not an HDF5 file");
    impl_->file = H5::H5File(path, H5F_ACC_RDONLY);
    const H5::Group root = impl_->file.openGroup("/");
    for (const char* key : {"hfcf", "mask", "n_star", "d_star", "split"})
      check(impl_->file.nameExists(key),
            "'" + path + "' is not an HSURE dataset (no /" + key + "): see docs/dataset.md");
    check(root.attrExists("kind"), "'" + path + "' is not an HSURE dataset (no 'kind' attribute): see docs/dataset.md");
    DatasetInfo& i = impl_->info;
    i.kind = read_string_attr(root, "kind");
    i.generator_version = read_string_attr(root, "generator_version");
    i.rig_yaml = read_string_attr(root, "rig_yaml");
    i.calibration_yaml = read_string_attr(root, "calibration_yaml");
    i.scene_config_yaml = read_string_attr(root, "scene_config_yaml");
    i.fringes.fringe_counts = read_array_attr<double>(root, "fringe_counts", H5::PredType::NATIVE_DOUBLE);
    i.fringes.carrier_periods_px = read_array_attr<double>(root, "carrier_periods_px", H5::PredType::NATIVE_DOUBLE);
    i.fringes.psp_steps = read_array_attr<int>(root, "psp_steps", H5::PredType::NATIVE_INT);
    const auto ps = read_array_attr<int>(root, "projector_size", H5::PredType::NATIVE_INT);
    i.fringes.projector_width = ps.at(0);
    i.fringes.projector_height = ps.at(1);
    i.fringes.axis = fpp::parse_phase_axis(read_string_attr(root, "phase_axis"));
    // Datasets written before heterodyne sets were supported are hierarchical.
    if (root.attrExists("unwrapping"))
      i.fringes.unwrapping = fpp::parse_unwrapping(read_string_attr(root, "unwrapping"));
    i.fringes.a = read_array_attr<double>(root, "fringe_a", H5::PredType::NATIVE_DOUBLE).at(0);
    i.fringes.b = read_array_attr<double>(root, "fringe_b", H5::PredType::NATIVE_DOUBLE).at(0);
    i.labels.full_scale = read_array_attr<double>(root, "full_scale", H5::PredType::NATIVE_DOUBLE).at(0);
    i.labels.amplitude_threshold =
        read_array_attr<double>(root, "amplitude_threshold", H5::PredType::NATIVE_DOUBLE).at(0);
    const auto vh = read_array_attr<double>(root, "valid_height_mm", H5::PredType::NATIVE_DOUBLE);
    i.labels.min_height_mm = vh.at(0);
    i.labels.max_height_mm = vh.at(1);
    i.sequence_frames = read_array_attr<int>(root, "sequence_frames", H5::PredType::NATIVE_INT).at(0);
    i.seed = read_array_attr<std::uint64_t>(root, "seed", H5::PredType::NATIVE_UINT64).at(0);
    i.has_truth = impl_->file.nameExists("truth");
    if (root.attrExists("shard")) {
      const auto sh = read_array_attr<int>(root, "shard", H5::PredType::NATIVE_INT);
      i.shard_index = sh.at(0);
      i.shard_count = sh.at(1);
      i.first_scene = sh.at(2);
      i.total_scenes = sh.at(3);
    }
    // Every map is checked against /hfcf before anything is read: the file
    // may come from another tool (docs/dataset.md).
    const H5::H5File& f = impl_->file;
    const std::vector<hsize_t> d = dims_of(f, path, "/hfcf", H5T_INTEGER);
    check(d.size() == 3 && d[0] > 0 && d[1] > 0 && d[2] > 0,
          "'" + path + "': /hfcf must be [scenes, height, width] with none of them 0");
    // Sizes a reader allocates for (the split, one frame) are bounded before anything is read.
    check(d[0] <= kMaxScenes && d[1] <= kMaxFrameSide && d[2] <= kMaxFrameSide,
          "'" + path + "': /hfcf is " + std::to_string(d[0]) + " x " + std::to_string(d[1]) + " x " +
              std::to_string(d[2]) + "; at most " + std::to_string(kMaxScenes) + " scenes of " +
              std::to_string(kMaxFrameSide) + " x " + std::to_string(kMaxFrameSide) + " pixels are read");
    check(i.fringes.fringe_counts.size() <= kMaxFrequencies,
          "'" + path + "': more than " + std::to_string(kMaxFrequencies) + " frequencies in fringe_counts");
    check(!i.fringes.fringe_counts.empty() && i.fringes.psp_steps.size() == i.fringes.fringe_counts.size(),
          "'" + path + "': the attributes fringe_counts and psp_steps must list one value per frequency");
    const hsize_t S = d[0], F = i.fringes.fringe_counts.size(), H = d[1], W = d[2];
    const std::string scenes = "[scenes, height, width] of /hfcf",
                      per_freq = "[scenes, frequencies, height, width]: /hfcf's and the fringe_counts attribute's";
    check_shape(f, path, "/mask", H5T_INTEGER, {S, H, W}, scenes);
    for (const auto& m : kFreqMaps) check_shape(f, path, "/" + m, H5T_NO_CLASS, {S, F, H, W}, per_freq);
    check_shape(f, path, "/height_psp_mm", H5T_NO_CLASS, {S, H, W}, scenes);
    check_shape(f, path, "/split", H5T_INTEGER, {S}, "one entry per scene of /hfcf");
    check_shape(f, path, "/seed", H5T_INTEGER, {S}, "one entry per scene of /hfcf");
    check_shape(f, path, "/scene_json", H5T_STRING, {S}, "one entry per scene of /hfcf");
    if (i.has_truth) {
      check_shape(f, path, "/truth/phase", H5T_NO_CLASS, {S, F, H, W}, per_freq);
      for (const char* m : {"/truth/projector_coord", "/truth/height_mm"})
        check_shape(f, path, m, H5T_NO_CLASS, {S, H, W}, scenes);
      for (const char* m : {"/truth/object_id", "/truth/shadow"})
        check_shape(f, path, m, H5T_INTEGER, {S, H, W}, scenes);
    }
    i.num_scenes = static_cast<int>(S);
    i.size = {static_cast<int>(W), static_cast<int>(H)};
    if (i.shard_count == 1) i.total_scenes = i.num_scenes;
    impl_->split.resize(i.num_scenes);
    impl_->file.openDataSet("/split").read(impl_->split.data(), H5::PredType::NATIVE_UINT8);
    for (int k = 0; k < i.num_scenes; ++k)
      check(impl_->split[k] <= kTest, "'" + path + "': /split[" + std::to_string(k) + "] is " +
                                          std::to_string(impl_->split[k]) +
                                          "; the codes are 0 = train, 1 = val, 2 = test");
  } catch (const H5::Exception& e) {
    throw Error("cannot read dataset '" + path + "': " + e.getDetailMsg() + " (corrupt or not an HSURE dataset?)");
  } catch (const std::out_of_range&) {
    throw Error("dataset '" + path + "' has malformed attributes");
  }
}

DatasetReader::~DatasetReader() {
  std::lock_guard<std::recursive_mutex> lock(h5_lock());
  impl_.reset();
}

const DatasetInfo& DatasetReader::info() const { return impl_->info; }
int DatasetReader::size() const { return impl_->info.num_scenes; }
const std::vector<std::uint8_t>& DatasetReader::split() const { return impl_->split; }

int DatasetReader::frequency_index(const std::string& name) const {
  const std::size_t n = impl_->info.fringes.num_frequencies();
  std::string known;
  for (std::size_t i = 0; i < n; ++i) {
    if (fpp::FringeSet::frequency_name(i, n) == name) return static_cast<int>(i);
    known += (i ? ", " : "") + fpp::FringeSet::frequency_name(i, n);
  }
  throw Error("dataset '" + impl_->path + "' has no frequency '" + name + "' (it has: " + known + ")");
}

bool DatasetReader::has(const std::string& name) const {
  std::lock_guard<std::recursive_mutex> lock(h5_lock());
  return impl_->file.nameExists(name);
}

cv::Mat DatasetReader::map(const std::string& name, int scene, int freq) const {
  std::lock_guard<std::recursive_mutex> lock(h5_lock());
  try {
    return read_slab(impl_->file, impl_->path, name, scene, freq, CV_32F, H5::PredType::NATIVE_FLOAT, size(),
                     impl_->info.size);
  } catch (const H5::Exception& e) {
    throw Error("cannot read '" + name + "' of scene " + std::to_string(scene) + " from '" + impl_->path +
                "': " + e.getDetailMsg());
  }
}

cv::Mat DatasetReader::map_u8(const std::string& name, int scene) const {
  std::lock_guard<std::recursive_mutex> lock(h5_lock());
  try {
    return read_slab(impl_->file, impl_->path, name, scene, -1, CV_8U, H5::PredType::NATIVE_UINT8, size(),
                     impl_->info.size);
  } catch (const H5::Exception& e) {
    throw Error("cannot read '" + name + "' of scene " + std::to_string(scene) + " from '" + impl_->path +
                "': " + e.getDetailMsg());
  }
}

SceneLabels DatasetReader::labels(int scene) const {
  SceneLabels L;
  L.hfcf = hfcf(scene);
  L.mask = mask(scene);
  const std::vector<std::vector<cv::Mat>*> per_freq = {&L.n_star, &L.d_star, &L.modulation, &L.phase_psp};
  for (std::size_t k = 0; k < kFreqMaps.size(); ++k)
    for (std::size_t i = 0; i < impl_->info.fringes.num_frequencies(); ++i)
      per_freq[k]->push_back(map("/" + kFreqMaps[k], scene, static_cast<int>(i)));
  L.height_psp_mm = map("/height_psp_mm", scene);
  return L;
}

GroundTruth DatasetReader::truth(int scene) const {
  check(impl_->info.has_truth, "dataset '" + impl_->path + "' has no ground truth (it was imported from captures)");
  GroundTruth t;
  for (std::size_t i = 0; i < impl_->info.fringes.num_frequencies(); ++i)
    t.phase.push_back(map("/truth/phase", scene, static_cast<int>(i)));
  t.projector_coord = map("/truth/projector_coord", scene);
  t.height_mm = map("/truth/height_mm", scene);
  t.object_id = map_u8("/truth/object_id", scene);
  t.shadow = map_u8("/truth/shadow", scene);
  return t;
}

cv::Mat DatasetReader::hfcf(int scene) const { return map_u8("/hfcf", scene); }
cv::Mat DatasetReader::mask(int scene) const { return map_u8("/mask", scene); }

std::uint64_t DatasetReader::seed(int scene) const {
  std::lock_guard<std::recursive_mutex> lock(h5_lock());
  check(scene >= 0 && scene < size(), "scene index out of range");
  try {
    return read_element<std::uint64_t>(impl_->file.openDataSet("/seed"), scene, H5::PredType::NATIVE_UINT64);
  } catch (const H5::Exception& e) {
    throw Error("cannot read /seed of scene " + std::to_string(scene) + " from '" + impl_->path +
                "': " + e.getDetailMsg());
  }
}

std::string DatasetReader::scene_json(int scene) const {
  std::lock_guard<std::recursive_mutex> lock(h5_lock());
  check(scene >= 0 && scene < size(), "scene index out of range");
  try {
    const H5::StrType t(H5::PredType::C_S1, H5T_VARIABLE);
    char* p = read_element<char*>(impl_->file.openDataSet("/scene_json"), scene, t);
    std::string s = p ? p : "";
    const hsize_t one = 1;
    H5Dvlen_reclaim(t.getId(), H5::DataSpace(1, &one).getId(), H5P_DEFAULT, &p);
    return s;
  } catch (const H5::Exception& e) {
    throw Error("cannot read /scene_json of scene " + std::to_string(scene) + " from '" + impl_->path +
                "' (variable-length strings expected): " + e.getDetailMsg());
  }
}

}  // namespace hsure::data
