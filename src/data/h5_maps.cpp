#include "data/h5_maps.h"

#include "util/error.h"

namespace hsure::data {

std::recursive_mutex& h5_lock() {
  static std::recursive_mutex m;
  return m;
}

H5::DSetCreatPropList chunked(const std::vector<hsize_t>& dims, bool compress) {
  H5::DSetCreatPropList p;
  std::vector<hsize_t> chunk = dims;
  chunk[0] = 1;
  p.setChunk(static_cast<int>(chunk.size()), chunk.data());
  if (compress) {
    p.setShuffle();
    p.setDeflate(4);
  }
  H5Pset_obj_track_times(p.getId(), false);
  return p;
}

void write_string_attr(H5::H5Object& obj, const std::string& name, const std::string& value) {
  H5::StrType t(H5::PredType::C_S1, H5T_VARIABLE);
  H5::Attribute a = obj.createAttribute(name, t, H5::DataSpace(H5S_SCALAR));
  const char* p = value.c_str();
  a.write(t, &p);
}

void write_scalar_attr(H5::H5Object& obj, const std::string& name, double v) {
  write_array_attr(obj, name, std::vector<double>{v}, H5::PredType::NATIVE_DOUBLE);
}

std::string read_string_attr(const H5::H5Object& obj, const std::string& name) {
  H5::Attribute a = obj.openAttribute(name);
  H5::StrType t = a.getStrType();
  std::string s;
  a.read(t, s);
  return s;
}

void create_maps(H5::H5File& f, const std::string& name, const H5::PredType& type, const std::vector<hsize_t>& dims,
                 bool compress) {
  H5::LinkCreatPropList lcpl;
  lcpl.setCreateIntermediateGroup(true);
  H5::DataSpace space(static_cast<int>(dims.size()), dims.data());
  f.createDataSet(name, type, space, chunked(dims, compress), H5::DSetAccPropList::DEFAULT, lcpl);
}

void write_slab(H5::DataSet ds, int index, int freq, const cv::Mat& m, const H5::PredType& mem) {
  check(m.isContinuous(), "internal: a map to write is not continuous");
  H5::DataSpace file_space = ds.getSpace();
  const int rank = file_space.getSimpleExtentNdims();
  std::vector<hsize_t> dims(rank), start(rank, 0), count(rank, 1);
  file_space.getSimpleExtentDims(dims.data());
  start[0] = index;
  if (rank == 4) start[1] = freq;
  count[rank - 2] = dims[rank - 2];
  count[rank - 1] = dims[rank - 1];
  check(static_cast<hsize_t>(m.rows) == dims[rank - 2] && static_cast<hsize_t>(m.cols) == dims[rank - 1],
        "a map of " + std::to_string(m.cols) + "x" + std::to_string(m.rows) + " does not match the dataset's size");
  file_space.selectHyperslab(H5S_SELECT_SET, count.data(), start.data());
  H5::DataSpace mem_space(rank, count.data());
  ds.write(m.data, mem, mem_space, file_space);
}

cv::Mat read_slab(const H5::H5File& f, const std::string& path, const std::string& name, int index, int freq, int type,
                  const H5::PredType& mem, int scenes) {
  check(index >= 0 && index < scenes, "scene " + std::to_string(index) + " is out of range (the dataset has " +
                                          std::to_string(scenes) + ")");
  check(f.nameExists(name), "dataset '" + path + "' has no '" + name + "'");
  H5::DataSet ds = f.openDataSet(name);
  H5::DataSpace fs = ds.getSpace();
  const int rank = fs.getSimpleExtentNdims();
  std::vector<hsize_t> dims(rank), start(rank, 0), count(rank, 1);
  fs.getSimpleExtentDims(dims.data());
  check((rank == 4) == (freq >= 0), "'" + name + "' " + (rank == 4 ? "needs a frequency" : "has no frequency axis"));
  if (rank == 4) check(static_cast<hsize_t>(freq) < dims[1], "frequency index out of range for '" + name + "'");
  start[0] = index;
  if (rank == 4) start[1] = freq;
  count[rank - 2] = dims[rank - 2];
  count[rank - 1] = dims[rank - 1];
  fs.selectHyperslab(H5S_SELECT_SET, count.data(), start.data());
  H5::DataSpace ms(rank, count.data());
  cv::Mat m(static_cast<int>(dims[rank - 2]), static_cast<int>(dims[rank - 1]), type);
  ds.read(m.data, mem, ms, fs);
  return m;
}
}  // namespace hsure::data
