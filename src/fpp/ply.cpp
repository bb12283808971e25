#include "fpp/ply.h"

#include <cmath>
#include <cstring>
#include <regex>
#include <sstream>

#include "util/atomic_file.h"
#include "util/error.h"

namespace hsure::fpp {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "the PLY writer assumes a little-endian host");

std::size_t write_ply(const std::string& path, const cv::Mat& xyz, const cv::Mat& valid,
                      const std::vector<PlyScalar>& scalars) {
  check(xyz.type() == CV_32FC3, "write_ply needs a CV_32FC3 xyz map");
  check(valid.type() == CV_8U && valid.size() == xyz.size(), "write_ply needs a CV_8U validity map of the xyz size");
  const std::regex name_ok("[A-Za-z_][A-Za-z0-9_]*");
  for (const auto& s : scalars) {
    check(std::regex_match(s.name, name_ok), "PLY property name '" + s.name + "' must match [A-Za-z_][A-Za-z0-9_]*");
    check(s.values.type() == CV_32F && s.values.size() == xyz.size(),
          "PLY scalar '" + s.name + "' must be a CV_32F map of the xyz size");
  }
  const std::size_t stride = 3 + scalars.size();
  std::vector<float> data;
  data.reserve(static_cast<std::size_t>(cv::countNonZero(valid)) * stride);
  for (int y = 0; y < xyz.rows; ++y)
    for (int x = 0; x < xyz.cols; ++x) {
      const cv::Vec3f& p = xyz.at<cv::Vec3f>(y, x);
      if (!valid.at<uchar>(y, x) || !std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) continue;
      data.insert(data.end(), {p[0], p[1], p[2]});
      for (const auto& s : scalars) data.push_back(s.values.at<float>(y, x));
    }
  const std::size_t n = data.size() / stride;
  std::ostringstream h;
  h << "ply\nformat binary_little_endian 1.0\ncomment written by HSURE\nelement vertex " << n << "\n"
    << "property float x\nproperty float y\nproperty float z\n";
  for (const auto& s : scalars) h << "property float " << s.name << "\n";
  h << "end_header\n";
  std::string bytes = h.str();
  const std::size_t header = bytes.size();
  bytes.resize(header + data.size() * sizeof(float));
  std::memcpy(bytes.data() + header, data.data(), data.size() * sizeof(float));
  write_file_atomic(path, bytes);
  return n;
}

PlyCloud read_ply(const std::string& path) {
  const auto bytes = read_file_bytes(path);
  const std::string text(bytes.begin(), bytes.end());
  const auto end = text.find("end_header\n");
  check(text.rfind("ply\n", 0) == 0 && end != std::string::npos, "'" + path + "' is not a PLY file");
  std::istringstream h(text.substr(0, end));
  PlyCloud c;
  std::size_t n = 0;
  bool binary_le = false;
  for (std::string line; std::getline(h, line);) {
    std::istringstream ls(line);
    std::string w, a, b;
    ls >> w >> a >> b;
    if (w == "format") binary_le = a == "binary_little_endian";
    if (w == "element") {
      check(a == "vertex", "'" + path + "': only vertex elements are supported");
      check(!b.empty() && b.size() <= 12 && b.find_first_not_of("0123456789") == std::string::npos,
            "'" + path + "': the vertex count '" + b + "' is not a number");
      n = std::stoul(b);
    }
    if (w == "property") {
      check(a == "float", "'" + path + "': only float properties are supported");
      c.properties.push_back(b);
    }
  }
  check(binary_le, "'" + path + "' is not binary little-endian");
  const std::size_t stride = c.properties.size(), offset = end + std::strlen("end_header\n");
  check(stride >= 3, "'" + path + "' declares fewer than the x, y, z properties");
  // n is bounded by the file's size before it multiplies anything.
  check(n <= bytes.size() && bytes.size() == offset + n * stride * sizeof(float),
        "'" + path + "' is truncated or has trailing data");
  c.vertices.assign(n, std::vector<float>(stride));
  for (std::size_t i = 0; i < n; ++i)
    std::memcpy(c.vertices[i].data(), bytes.data() + offset + i * stride * sizeof(float), stride * sizeof(float));
  return c;
}

}  // namespace hsure::fpp
