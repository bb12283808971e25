#pragma once
// HDF5 building blocks shared by the dataset and the prediction files:
// per-scene map datasets [S, (F,) H, W] chunked one scene at a time,
// deflate-compressed, with no modification times (bitwise reproducible
// files), plus attribute helpers. Debian's HDF5 is the serial build: every
// call must hold h5_lock().
#include <H5Cpp.h>
#include <opencv2/core.hpp>

#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace hsure::data {

// What the dataset and prediction readers accept before reading anything (a
// hostile file may declare any size): at most this many scenes, frequencies
// and pixels per frame side (the camera bound of fpp::Calibration).
constexpr unsigned long long kMaxScenes = 10'000'000, kMaxFrequencies = 16, kMaxFrameSide = 16384;

std::recursive_mutex& h5_lock();

// File access for our writers: closing the file closes every object still
// open in it and flushes everything (instead of deferring the real close
// until the last object goes), so that a failed flush at the end, e.g. on a
// full disk, is reported by the close.
H5::FileAccPropList strict_close();
// Flushes and closes a file being written, and resets f; throws
// hsure::Error naming path when either fails, after abandoning the file.
void close_checked(std::unique_ptr<H5::H5File>& f, const std::string& path);
// For failure paths and destructors: closes f without throwing. A file whose
// close failed (a full disk) is left to the operating system: HDF5 crashes
// when such a file is closed a second time, as H5File's destructor would.
void abandon(std::unique_ptr<H5::H5File>& f) noexcept;

// Chunk (1, ...), times not tracked; with shuffle + deflate 4 when compressed.
H5::DSetCreatPropList chunked(const std::vector<hsize_t>& dims, bool compress = true);
// Creates a dataset (intermediate groups too) of per-scene maps.
void create_maps(H5::H5File& f, const std::string& name, const H5::PredType& type, const std::vector<hsize_t>& dims,
                 bool compress = true);
// Writes map m of scene `index` (and frequency `freq` for 4-D datasets).
void write_slab(H5::DataSet ds, int index, int freq, const cv::Mat& m, const H5::PredType& mem);
// Reads it back as a cv::Mat of `type` (CV_32F, CV_8U, CV_32S), after
// checking that the dataset is numeric, [scenes, (F,) H, W] with H x W = size.
cv::Mat read_slab(const H5::H5File& f, const std::string& path, const std::string& name, int index, int freq, int type,
                  const H5::PredType& mem, int scenes, cv::Size size);

// Files written by other tools are checked before anything is read from
// them: dataset `name` of `path` must exist, hold values of class `cls`
// (H5T_INTEGER, H5T_FLOAT, H5T_STRING; H5T_NO_CLASS: any number) and have
// exactly the dimensions `expected`; `meaning` spells them out for the
// message, e.g. "[scenes, height, width] of /hfcf".
void check_shape(const H5::H5File& f, const std::string& path, const std::string& name, H5T_class_t cls,
                 const std::vector<hsize_t>& expected, const std::string& meaning);
// The dimensions of dataset `name` (which must exist and be of class cls).
std::vector<hsize_t> dims_of(const H5::H5File& f, const std::string& path, const std::string& name, H5T_class_t cls);

void write_string_attr(H5::H5Object& obj, const std::string& name, const std::string& value);
void write_scalar_attr(H5::H5Object& obj, const std::string& name, double v);
std::string read_string_attr(const H5::H5Object& obj, const std::string& name);

template <class T>
void write_array_attr(H5::H5Object& obj, const std::string& name, const std::vector<T>& v, const H5::PredType& type) {
  const hsize_t n = v.size();
  H5::Attribute a = obj.createAttribute(name, type, H5::DataSpace(1, &n));
  a.write(type, v.data());
}

template <class T>
std::vector<T> read_array_attr(const H5::H5Object& obj, const std::string& name, const H5::PredType& type) {
  H5::Attribute a = obj.openAttribute(name);
  const hssize_t n = a.getSpace().getSimpleExtentNpoints();
  std::vector<T> v(static_cast<std::size_t>(n));
  a.read(type, v.data());
  return v;
}

template <class T>
void write_element(H5::DataSet ds, int index, const T& value, const H5::DataType& type) {
  H5::DataSpace fs = ds.getSpace();
  const hsize_t start = index, one = 1;
  fs.selectHyperslab(H5S_SELECT_SET, &one, &start);
  H5::DataSpace ms(1, &one);
  ds.write(&value, type, ms, fs);
  ds.close();  // a failed flush throws here (see write_slab)
}

template <class T>
T read_element(const H5::DataSet& ds, int index, const H5::DataType& type) {
  H5::DataSpace fs = ds.getSpace();
  const hsize_t start = index, one = 1;
  fs.selectHyperslab(H5S_SELECT_SET, &one, &start);
  H5::DataSpace ms(1, &one);
  T value{};
  ds.read(&value, type, ms, fs);
  return value;
}

}  // namespace hsure::data
