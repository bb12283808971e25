#include "data/h5_maps.h"

#include "util/error.h"

namespace hsure::data {

std::recursive_mutex& h5_lock() {
  static std::recursive_mutex m;
  return m;
}

H5::FileAccPropList strict_close() {
  H5::FileAccPropList p;
  p.setFcloseDegree(H5F_CLOSE_STRONG);
  return p;
}

void close_checked(std::unique_ptr<H5::H5File>& f, const std::string& path) {
  try {
    f->flush(H5F_SCOPE_GLOBAL);
    f->close();
    f.reset();
  } catch (const H5::Exception& e) {
    abandon(f);
    throw Error("cannot finish writing '" + path + "': " + e.getDetailMsg() + " (is the disk full?)");
  }
}

void abandon(std::unique_ptr<H5::H5File>& f) noexcept {
  if (!f) return;
  try {
    f->close();
    f.reset();
  } catch (...) {
    (void)f.release();  // deliberately leaked: see h5_maps.h
  }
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
  HSURE_CHECK(m.isContinuous(), "a map to write is not continuous");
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
  // Closed here, not by the destructor: the chunk is written out at the
  // close, and a failure there (a full disk) must throw, not only print.
  ds.close();
}

namespace {
std::string shape_string(const std::vector<hsize_t>& d) {
  std::string s = "[";
  for (std::size_t i = 0; i < d.size(); ++i) s += (i ? ", " : "") + std::to_string(d[i]);
  return s + "]";
}

bool class_ok(H5T_class_t have, H5T_class_t want) {
  if (want == H5T_NO_CLASS) return have == H5T_INTEGER || have == H5T_FLOAT;
  return have == want;
}

std::string class_name(H5T_class_t c) {
  switch (c) {
    case H5T_INTEGER:
      return "integers";
    case H5T_FLOAT:
      return "floating-point numbers";
    case H5T_STRING:
      return "strings";
    case H5T_NO_CLASS:
      return "numbers";
    default:
      return "values of another HDF5 type class";
  }
}
}  // namespace

namespace {
H5::DataSet open_checked(const H5::H5File& f, const std::string& path, const std::string& name) {
  check(f.nameExists(name), "'" + path + "' has no '" + name + "' (see docs/dataset.md for the layout)");
  check(f.childObjType(name) == H5O_TYPE_DATASET, "'" + path + "': '" + name + "' is not a dataset");
  return f.openDataSet(name);
}

std::vector<hsize_t> dims_of(const H5::DataSet& ds, const std::string& path, const std::string& name, H5T_class_t cls) {
  const H5T_class_t have = ds.getTypeClass();
  check(class_ok(have, cls), "'" + path + "': '" + name + "' holds " + class_name(have) + " but must hold " +
                                 class_name(cls) + " (see docs/dataset.md)");
  const H5::DataSpace space = ds.getSpace();
  check(space.getSimpleExtentType() == H5S_SIMPLE,
        "'" + path + "': '" + name + "' is a scalar or empty dataset, not an array (see docs/dataset.md)");
  std::vector<hsize_t> d(static_cast<std::size_t>(space.getSimpleExtentNdims()));
  space.getSimpleExtentDims(d.data());
  return d;
}
}  // namespace

std::vector<hsize_t> dims_of(const H5::H5File& f, const std::string& path, const std::string& name, H5T_class_t cls) {
  return dims_of(open_checked(f, path, name), path, name, cls);
}

void check_shape(const H5::H5File& f, const std::string& path, const std::string& name, H5T_class_t cls,
                 const std::vector<hsize_t>& expected, const std::string& meaning) {
  const std::vector<hsize_t> d = dims_of(f, path, name, cls);
  check(d == expected, "'" + path + "': '" + name + "' is " + shape_string(d) + " but must be " +
                           shape_string(expected) + " (" + meaning +
                           "): the file is inconsistent; was it written or "
                           "edited by another tool? (docs/dataset.md)");
}

cv::Mat read_slab(const H5::H5File& f, const std::string& path, const std::string& name, int index, int freq, int type,
                  const H5::PredType& mem, int scenes, cv::Size size) {
  check(index >= 0 && index < scenes,
        "scene " + std::to_string(index) + " is out of range (the dataset has " + std::to_string(scenes) + ")");
  H5::DataSet ds = open_checked(f, path, name);
  const std::vector<hsize_t> dims = dims_of(ds, path, name, H5T_NO_CLASS);
  const int rank = static_cast<int>(dims.size());
  check(rank == 3 || rank == 4, "'" + path + "': '" + name + "' has " + std::to_string(rank) +
                                    " dimensions but a map must be [scenes, (frequencies,) height, width]");
  check(dims[0] == static_cast<hsize_t>(scenes) && dims[rank - 2] == static_cast<hsize_t>(size.height) &&
            dims[rank - 1] == static_cast<hsize_t>(size.width),
        "'" + path + "': '" + name + "' is " + shape_string(dims) + " but the file has " + std::to_string(scenes) +
            " scenes of " + std::to_string(size.width) + "x" + std::to_string(size.height) +
            " pixels: the file is inconsistent (docs/dataset.md)");
  check((rank == 4) == (freq >= 0), "'" + name + "' " + (rank == 4 ? "needs a frequency" : "has no frequency axis"));
  if (rank == 4) check(static_cast<hsize_t>(freq) < dims[1], "frequency index out of range for '" + name + "'");
  H5::DataSpace fs = ds.getSpace();
  std::vector<hsize_t> start(rank, 0), count(rank, 1);
  start[0] = index;
  if (rank == 4) start[1] = freq;
  count[rank - 2] = dims[rank - 2];
  count[rank - 1] = dims[rank - 1];
  fs.selectHyperslab(H5S_SELECT_SET, count.data(), start.data());
  H5::DataSpace ms(rank, count.data());
  cv::Mat m(size.height, size.width, type);
  ds.read(m.data, mem, ms, fs);
  return m;
}
}  // namespace hsure::data
