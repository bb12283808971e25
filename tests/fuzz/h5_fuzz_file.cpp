#include "h5_fuzz_file.h"

#include <hdf5.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>

namespace hsure::fuzz {

namespace {

hid_t native(char type) {
  switch (type) {
    case 'u':
      return H5T_NATIVE_UINT8;
    case 'i':
      return H5T_NATIVE_INT32;
    case 'U':
      return H5T_NATIVE_UINT64;
    default:
      return H5T_NATIVE_FLOAT;
  }
}

unsigned long long size_of(char letter, const Sizes& s) {
  switch (letter) {
    case 'S':
      return s.S;
    case 'F':
      return s.F;
    case 'H':
      return s.H;
    case 'W':
      return s.W;
    default:
      return 3;
  }
}

void write_string_data(hid_t file, const std::string& name, const std::vector<hsize_t>& dims, const std::string& text) {
  const hid_t type = H5Tcopy(H5T_C_S1);
  H5Tset_size(type, H5T_VARIABLE);
  const hid_t space = H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
  const hid_t lcpl = H5Pcreate(H5P_LINK_CREATE);
  H5Pset_create_intermediate_group(lcpl, 1);
  const hid_t set = H5Dcreate2(file, name.c_str(), type, space, lcpl, H5P_DEFAULT, H5P_DEFAULT);
  hsize_t n = 1;
  for (hsize_t d : dims) n *= d;
  if (set >= 0 && n <= 4096) {
    std::vector<const char*> ptrs(n, text.c_str());
    H5Dwrite(set, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, ptrs.data());
  }
  if (set >= 0) H5Dclose(set);
  H5Pclose(lcpl);
  H5Sclose(space);
  H5Tclose(type);
}

void write_map(hid_t file, ByteReader& in, const Sizes& sizes, const MapSpec& m) {
  std::vector<hsize_t> dims;
  for (char c : m.dims) dims.push_back(size_of(c, sizes));
  char type = m.type;
  double value = m.value;
  std::string text = m.text;
  switch (in.pick(16)) {
    case 10:
      return;  // absent
    case 11:
      type = type == 's' ? 'f' : (type == 'f' ? 'i' : (in.pick(2) ? 'f' : 's'));
      break;
    case 12:
      if (!dims.empty() && in.pick(2))
        dims.pop_back();
      else
        dims.push_back(1 + in.pick(3));
      break;
    case 13:
      if (!dims.empty()) {
        hsize_t& d = dims[in.pick(static_cast<int>(dims.size()))];
        const int how = in.pick(4);
        d = how == 0 ? 0 : how == 1 ? d + 1 : how == 2 ? (d > 0 ? d - 1 : 0) : hsize_t(1) << 31;
      }
      break;
    case 14:
      value = in.pick(2) ? std::nan("") : std::numeric_limits<double>::infinity();
      break;
    case 15:
      value = in.pick(2) ? 255 : -1e30;
      text = "{\"not\": ";
      break;
    default:
      break;
  }
  if (type == 's') return write_string_data(file, m.name, dims, text);
  const hid_t space =
      dims.empty() ? H5Screate(H5S_SCALAR) : H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
  const hid_t lcpl = H5Pcreate(H5P_LINK_CREATE);
  H5Pset_create_intermediate_group(lcpl, 1);
  const hid_t set = H5Dcreate2(file, m.name.c_str(), native(type), space, lcpl, H5P_DEFAULT, H5P_DEFAULT);
  hsize_t n = 1;
  for (hsize_t d : dims) n *= d;
  // A huge dataspace stays unwritten (read back as fill values): the point
  // is what a reader does with its declared size.
  if (set >= 0 && n <= 100000) {
    std::vector<double> buf(n, value);
    for (int k = in.pick(4); k > 0 && n > 0; --k) buf[in.u32() % n] = static_cast<double>(static_cast<int8_t>(in.u8()));
    H5Dwrite(set, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data());
  }
  if (set >= 0) H5Dclose(set);
  H5Pclose(lcpl);
  H5Sclose(space);
}

void write_attr(hid_t root, ByteReader& in, const AttrSpec& a) {
  char type = a.type;
  std::vector<double> values = a.values;
  std::string text = a.text;
  switch (in.pick(12)) {
    case 8:
      return;  // absent
    case 9:
      type = type == 's' ? 'd' : 's';
      break;
    case 10:
      if (in.pick(2) && !values.empty())
        values.pop_back();
      else
        values.push_back(values.empty() ? 1 : values.back());
      text = text.substr(0, text.size() / 2);
      break;
    case 11:
      for (double& v : values) v = in.pick(2) ? std::nan("") : -static_cast<double>(in.u32());
      text = std::string(1 + in.pick(8), static_cast<char>(in.u8()));
      break;
    default:
      break;
  }
  if (type == 's') {
    const hid_t t = H5Tcopy(H5T_C_S1);
    H5Tset_size(t, H5T_VARIABLE);
    const hid_t space = H5Screate(H5S_SCALAR);
    const hid_t attr = H5Acreate2(root, a.name.c_str(), t, space, H5P_DEFAULT, H5P_DEFAULT);
    const char* p = text.c_str();
    if (attr >= 0) {
      H5Awrite(attr, t, &p);
      H5Aclose(attr);
    }
    H5Sclose(space);
    H5Tclose(t);
    return;
  }
  const hsize_t n = values.size();
  const hid_t space = H5Screate_simple(1, &n, nullptr);
  const hid_t stored = type == 'i' ? H5T_STD_I32LE : type == 'U' ? H5T_STD_U64LE : H5T_IEEE_F64LE;
  const hid_t attr = H5Acreate2(root, a.name.c_str(), stored, space, H5P_DEFAULT, H5P_DEFAULT);
  if (attr >= 0) {
    if (n > 0) H5Awrite(attr, H5T_NATIVE_DOUBLE, values.data());
    H5Aclose(attr);
  }
  H5Sclose(space);
}

}  // namespace

Sizes read_sizes(ByteReader& in) {
  Sizes s;
  s.S = 1 + (in.u8() + 1) % 4;
  s.F = 1 + (in.u8() + 2) % 4;
  s.H = 1 + (in.u8() + 3) % 9;
  s.W = 1 + (in.u8() + 4) % 9;
  return s;
}

void write_h5(const std::string& path, ByteReader& in, const Sizes& sizes, const std::vector<MapSpec>& maps,
              const std::vector<AttrSpec>& attrs) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  if (file < 0) return;
  for (const auto& m : maps) write_map(file, in, sizes, m);
  const hid_t root = H5Gopen2(file, "/", H5P_DEFAULT);
  for (const auto& a : attrs) write_attr(root, in, a);
  H5Gclose(root);
  H5Fclose(file);
}

void damage_file(const std::string& path, ByteReader& in) {
  std::string bytes;
  {
    std::ifstream f(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(f), {});
  }
  if (bytes.empty()) return;
  for (int k = in.pick(8); k > 0; --k) bytes[in.u32() % bytes.size()] = static_cast<char>(in.u8());
  if (in.pick(4) == 3) bytes.resize(in.u32() % bytes.size());
  std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
}

}  // namespace hsure::fuzz
