#include "data/h5_io.h"

#include <H5Cpp.h>

#include <filesystem>

#include "data/h5_maps.h"
#include "util/atomic_file.h"
#include "util/error.h"

namespace hsure::data {

bool is_h5_path(const std::string& spec) { return spec.find(":/") != std::string::npos; }

H5Path parse_h5_path(const std::string& spec) {
  const auto pos = spec.find(":/");
  check(pos != std::string::npos && pos > 0, "'" + spec + "' is not of the form file.h5:/dataset");
  return {spec.substr(0, pos), spec.substr(pos + 1)};
}

cv::Mat read_h5_map(const std::string& file, const std::string& dataset) {
  check(std::filesystem::is_regular_file(file), "HDF5 file '" + file + "' does not exist");
  H5::Exception::dontPrint();
  try {
    check(H5::H5File::isHdf5(file), "'" + file + "' is not an HDF5 file");
    H5::H5File f(file, H5F_ACC_RDONLY);
    check(f.nameExists(dataset), "HDF5 file '" + file + "' has no dataset '" + dataset + "'");
    H5::DataSet ds = f.openDataSet(dataset);
    H5::DataSpace space = ds.getSpace();
    check(space.getSimpleExtentNdims() == 2, "dataset '" + file + ":" + dataset + "' must be 2-D, it has " +
                                                 std::to_string(space.getSimpleExtentNdims()) + " dimensions");
    hsize_t dims[2];
    space.getSimpleExtentDims(dims);
    cv::Mat m(static_cast<int>(dims[0]), static_cast<int>(dims[1]), CV_32F);
    ds.read(m.ptr<float>(), H5::PredType::NATIVE_FLOAT);
    return m;
  } catch (const H5::Exception& e) {
    throw Error("cannot read '" + file + ":" + dataset + "': " + e.getDetailMsg());
  }
}

void write_h5_map(const std::string& file, const std::string& dataset, const cv::Mat& map) {
  check(map.type() == CV_32F && map.dims == 2, "write_h5_map needs a 2-D CV_32F map");
  const cv::Mat m = map.isContinuous() ? map : map.clone();
  H5::Exception::dontPrint();
  std::lock_guard<std::recursive_mutex> lock(h5_lock());
  write_atomic_with(file, [&](const std::string& tmp) {
    try {
      auto f = std::make_unique<H5::H5File>(tmp, H5F_ACC_TRUNC, H5::FileCreatPropList::DEFAULT, strict_close());
      try {
        H5::LinkCreatPropList lcpl;
        lcpl.setCreateIntermediateGroup(true);
        const hsize_t dims[2] = {static_cast<hsize_t>(m.rows), static_cast<hsize_t>(m.cols)};
        H5::DataSpace space(2, dims);
        H5::DataSet ds = f->createDataSet(dataset, H5::PredType::IEEE_F32LE, space, H5::DSetCreatPropList::DEFAULT,
                                          H5::DSetAccPropList::DEFAULT, lcpl);
        ds.write(m.ptr<float>(), H5::PredType::NATIVE_FLOAT);
        ds.close();
      } catch (...) {
        abandon(f);
        throw;
      }
      close_checked(f, file);
    } catch (const H5::Exception& e) {
      throw Error("cannot write '" + file + ":" + dataset + "': " + e.getDetailMsg());
    }
  });
}

}  // namespace hsure::data
