#include "fpp/calibration.h"

#include <opencv2/calib3d.hpp>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <regex>
#include <set>
#include <stdexcept>

#include "util/atomic_file.h"
#include "util/error.h"

namespace hsure::fpp {

namespace {

std::string shape(const cv::Mat& m) { return std::to_string(m.rows) + "x" + std::to_string(m.cols); }

cv::Mat read_matrix(const cv::FileNode& node, const std::string& key, const std::string& file) {
  cv::Mat m;
  try {
    if (node.isSeq()) {
      std::vector<double> v;
      node >> v;
      m = cv::Mat(v, true).t();
    } else {
      node >> m;
    }
  } catch (const cv::Exception&) {
    throw Error("calibration '" + file + "': '" + key + "' is not a matrix (expected !!opencv-matrix or a list)");
  }
  check(!m.empty(), "calibration '" + file + "': '" + key + "' is empty");
  m.convertTo(m, CV_64F);
  check(cv::checkRange(m), "calibration '" + file + "': '" + key + "' contains NaN or infinite values");
  return m;
}

cv::Matx33d read_33(const cv::FileNode& node, const std::string& key, const std::string& file) {
  cv::Mat m = read_matrix(node, key, file);
  check(m.total() == 9, "calibration '" + file + "': '" + key + "' must be 3x3, got " + shape(m));
  return cv::Matx33d(m.reshape(1, 3));
}

cv::Vec3d read_3(const cv::FileNode& node, const std::string& key, const std::string& file) {
  cv::Mat m = read_matrix(node, key, file);
  check(m.total() == 3, "calibration '" + file + "': '" + key + "' must have 3 elements, got " + shape(m));
  return {m.at<double>(0), m.at<double>(1), m.at<double>(2)};
}

cv::Mat read_dist(const cv::FileNode& node, const std::string& key, const std::string& file) {
  if (node.empty() || node.isNone()) return cv::Mat();
  cv::Mat m = read_matrix(node, key, file).reshape(1, 1);
  const std::set<int> ok = {4, 5, 8, 12, 14};
  check(ok.count(static_cast<int>(m.total())), "calibration '" + file + "': '" + key +
                                                   "' must have 4, 5, 8, 12 or 14 coefficients, got " +
                                                   std::to_string(m.total()));
  return m;
}

cv::Size read_size(const cv::FileNode& node, const std::string& key, const std::string& file) {
  check(!node.empty(), "calibration '" + file + "': missing '" + key + "' ([width, height])");
  std::vector<int> v;
  try {
    node >> v;
  } catch (const cv::Exception&) {
    throw Error("calibration '" + file + "': '" + key + "' must be [width, height]");
  }
  check(v.size() == 2, "calibration '" + file + "': '" + key + "' must be [width, height]");
  return {v[0], v[1]};
}

void reject_unknown(const cv::FileNode& node, const std::set<std::string>& known, const std::string& where,
                    const std::string& file) {
  for (const auto& k : node.keys())
    check(known.count(k), "calibration '" + file + "': unknown key '" + where + k +
                              "' (see docs/calibration.md for the accepted keys)");
}

DeviceModel read_device(const cv::FileNode& node, const std::string& name, const std::string& file) {
  check(node.isMap(), "calibration '" + file + "': '" + name + "' must be a mapping with K, R, t, width, height");
  reject_unknown(node, {"K", "dist", "R", "t", "width", "height"}, name + ".", file);
  for (const char* key : {"K", "R", "t", "width", "height"})
    check(!node[key].empty(), "calibration '" + file + "': missing '" + name + "." + key + "'");
  DeviceModel d;
  d.K = read_33(node["K"], name + ".K", file);
  d.dist = read_dist(node["dist"], name + ".dist", file);
  d.R = read_33(node["R"], name + ".R", file);
  d.t = read_3(node["t"], name + ".t", file);
  // Checked as a double before the cast: a value beyond int is undefined
  // behaviour in the cast itself (found by the fuzzer, tests/fuzz).
  auto side = [&](const char* key) {
    const double v = node[key].real();
    check(std::isfinite(v) && v >= 1 && v <= 16384 && v == std::floor(v),
          "calibration '" + file + "': '" + name + "." + key + "' must be a whole number of pixels from 1 to 16384");
    return static_cast<int>(v);
  };
  d.size = {side("width"), side("height")};
  return d;
}

void write_device(cv::FileStorage& fs, const std::string& name, const DeviceModel& d) {
  fs << name << "{";
  fs << "K" << cv::Mat(d.K);
  if (!d.dist.empty()) fs << "dist" << d.dist;
  fs << "R" << cv::Mat(d.R) << "t" << cv::Mat(d.t) << "width" << d.size.width << "height" << d.size.height;
  fs << "}";
}

}  // namespace

cv::Matx33d look_at(const cv::Vec3d& eye, const cv::Vec3d& target, const cv::Vec3d& x_hint) {
  const cv::Vec3d z = cv::normalize(target - eye);
  const cv::Vec3d x = cv::normalize(x_hint - z * z.dot(x_hint));
  const cv::Vec3d y = z.cross(x);
  return cv::Matx33d(x[0], x[1], x[2], y[0], y[1], y[2], z[0], z[1], z[2]);
}

cv::Matx34d DeviceModel::P() const {
  cv::Matx34d Rt;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) Rt(r, c) = R(r, c);
    Rt(r, 3) = t[r];
  }
  return K * Rt;
}

cv::Point2d DeviceModel::project(const cv::Vec3d& X) const {
  const cv::Vec3d Xc = R * X + t;
  if (!has_distortion()) {
    const cv::Vec3d p = K * Xc;
    return {p[0] / p[2], p[1] / p[2]};
  }
  std::vector<cv::Point3d> obj = {cv::Point3d(Xc[0], Xc[1], Xc[2])};
  std::vector<cv::Point2d> img;
  cv::projectPoints(obj, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Mat(K), dist, img);
  return img[0];
}

void DeviceModel::Check(const std::string& name) const {
  // Beyond 16384 px per side no map of the pipeline fits in memory.
  check(size.width > 0 && size.height > 0 && size.width <= 16384 && size.height <= 16384,
        name + " resolution must be positive and at most 16384 px per side, got " + std::to_string(size.width) + "x" +
            std::to_string(size.height));
  for (int i = 0; i < 9; ++i)
    check(std::isfinite(K.val[i]) && std::isfinite(R.val[i]), name + ".K and " + name + ".R must be finite numbers");
  check(K(0, 0) > 0 && K(1, 1) > 0 && K(2, 2) == 1.0 && K(1, 0) == 0 && K(2, 0) == 0 && K(2, 1) == 0,
        name + ".K must be upper triangular with positive focal lengths and K[2][2] = 1");
  const cv::Matx33d I = R.t() * R;
  check(cv::norm(I - cv::Matx33d::eye()) < 1e-6 && cv::determinant(R) > 0,
        name + ".R must be a rotation matrix (orthonormal, det = +1)");
}

void Calibration::Check() const {
  camera.Check("camera");
  projector.Check("projector");
  check(fringe_count > 0 && std::isfinite(fringe_count), "fringe_count must be positive");
  for (int i = 0; i < 4; ++i) check(std::isfinite(reference_plane[i]), "reference_plane must be finite numbers");
  const double n = cv::norm(cv::Vec3d(reference_plane[0], reference_plane[1], reference_plane[2]));
  check(std::abs(n - 1.0) < 1e-6, "reference_plane normal [nx, ny, nz] must have unit length");
  check(cv::norm(camera.centre() - projector.centre()) > 0,
        "camera and projector centres coincide: no baseline to triangulate");
}

double Calibration::projector_coordinate(double absolute_phase) const {
  const int L = axis == PhaseAxis::Rows ? projector.size.height : projector.size.width;
  return absolute_phase * L / (2.0 * M_PI * fringe_count);
}

double Calibration::absolute_phase(double c) const {
  const int L = axis == PhaseAxis::Rows ? projector.size.height : projector.size.width;
  return 2.0 * M_PI * fringe_count * c / L;
}

double Calibration::height(const cv::Vec3d& X) const {
  return reference_plane[0] * X[0] + reference_plane[1] * X[1] + reference_plane[2] * X[2] + reference_plane[3];
}

namespace {

// OpenCV's YAML parser trusts a matrix's declared size: "rows:" followed by a
// stray byte was read as a size of tens of GB (found by the fuzzer,
// tests/fuzz). A calibration holds only small matrices, so every rows/cols
// value must be a plain integer of at most 16 before OpenCV sees the text.
void check_calibration_text(const std::string& text, const std::string& name) {
  check(text.size() <= (1u << 20), "calibration '" + name + "' is larger than 1 MB: not a calibration file");
  static const std::regex size_key(R"((^|[\s{,])(rows|cols)\s*:([^\n,}]*))");
  for (std::sregex_iterator it(text.begin(), text.end(), size_key), end; it != end; ++it) {
    const std::string value = std::regex_replace((*it)[3].str(), std::regex(R"(^\s+|\s+$)"), "");
    const bool ok = !value.empty() && value.size() <= 2 &&
                    std::all_of(value.begin(), value.end(), [](unsigned char ch) { return std::isdigit(ch) != 0; }) &&
                    std::stoi(value) >= 1 && std::stoi(value) <= 16;
    check(ok, "calibration '" + name + "': a matrix declares " + (*it)[2].str() + ": '" + value +
                  "'; the matrices of a calibration have 1 to 16 rows and columns (a damaged file?)");
  }
}

Calibration parse_calibration(cv::FileStorage& fs, const std::string& path, const CalibrationOverrides& overrides) {
  const cv::FileNode root = fs.root();
  check(root.isMap(), "calibration '" + path + "' must be a mapping");
  Calibration c;
  const bool stereo = !root["K1"].empty() || !root["M1"].empty();
  if (stereo) {
    // Extra matrices that stereo calibration tools write next to the needed ones.
    reject_unknown(root,
                   {"K1",
                    "M1",
                    "D1",
                    "K2",
                    "M2",
                    "D2",
                    "R",
                    "T",
                    "size1",
                    "size2",
                    "phase_axis",
                    "fringe_count",
                    "reference_plane",
                    "E",
                    "F",
                    "R1",
                    "R2",
                    "P1",
                    "P2",
                    "Q",
                    "rms",
                    "image_width",
                    "image_height"},
                   "", path);
    auto pick = [&](const char* a, const char* b) { return !root[a].empty() ? root[a] : root[b]; };
    check(!pick("K2", "M2").empty() && !root["R"].empty() && !root["T"].empty(),
          "calibration '" + path + "': a stereo calibration needs K1, K2, R and T");
    c.camera.K = read_33(pick("K1", "M1"), "K1", path);
    c.camera.dist = read_dist(root["D1"], "D1", path);
    c.camera.size = read_size(root["size1"], "size1", path);
    c.projector.K = read_33(pick("K2", "M2"), "K2", path);
    c.projector.dist = read_dist(root["D2"], "D2", path);
    c.projector.size = read_size(root["size2"], "size2", path);
    c.projector.R = read_33(root["R"], "R", path);
    c.projector.t = read_3(root["T"], "T", path);
  } else {
    reject_unknown(root, {"camera", "projector", "phase_axis", "fringe_count", "reference_plane"}, "", path);
    check(!root["camera"].empty() && !root["projector"].empty(),
          "calibration '" + path + "': needs 'camera' and 'projector' sections (or OpenCV stereo keys K1, K2, R, T)");
    c.camera = read_device(root["camera"], "camera", path);
    c.projector = read_device(root["projector"], "projector", path);
  }
  if (!root["phase_axis"].empty()) c.axis = parse_phase_axis(static_cast<std::string>(root["phase_axis"]));
  if (!root["fringe_count"].empty())
    c.fringe_count = root["fringe_count"].real();
  else
    check(overrides.fringe_count.has_value(),
          "calibration '" + path +
              "': missing 'fringe_count' (periods of the highest frequency); add it or pass --periods");
  if (!root["reference_plane"].empty()) {
    cv::Mat p = read_matrix(root["reference_plane"], "reference_plane", path);
    check(p.total() == 4, "calibration '" + path + "': reference_plane must be [nx, ny, nz, d]");
    c.reference_plane = {p.at<double>(0), p.at<double>(1), p.at<double>(2), p.at<double>(3)};
  }
  if (overrides.axis) c.axis = *overrides.axis;
  if (overrides.fringe_count) c.fringe_count = *overrides.fringe_count;
  try {
    c.Check();
  } catch (const Error& e) {
    throw Error("calibration '" + path + "': " + e.what());
  }
  return c;
}

}  // namespace

Calibration in_reference_frame(const Calibration& c) {
  c.Check();
  cv::Vec3d n(c.reference_plane[0], c.reference_plane[1], c.reference_plane[2]);
  const double scale = cv::norm(n), d = c.reference_plane[3] / scale;
  n /= scale;
  const cv::Vec3d centre = c.camera.centre(), axis = c.camera.R.t() * cv::Vec3d(0, 0, 1);
  check(std::abs(n.dot(axis)) > 1e-6, "the camera's optical axis is parallel to the reference plane");
  // centre + s axis on the plane: n . X + d = 0.
  const cv::Vec3d O = centre - ((n.dot(centre) + d) / n.dot(axis)) * axis;
  const cv::Vec3d x_cam = c.camera.R.t() * cv::Vec3d(1, 0, 0);
  const cv::Vec3d x = cv::normalize(x_cam - n * n.dot(x_cam)), y = n.cross(x);
  const cv::Matx33d Q(x[0], x[1], x[2], y[0], y[1], y[2], n[0], n[1], n[2]);  // old world -> new
  Calibration out = c;
  for (DeviceModel* dev : {&out.camera, &out.projector}) {
    dev->t = dev->t + dev->R * O;
    dev->R = dev->R * Q.t();
  }
  out.reference_plane = {0, 0, 1, 0};
  out.Check();
  return out;
}

Calibration load_calibration(const std::string& path, const CalibrationOverrides& overrides) {
  check(std::filesystem::is_regular_file(path), "calibration file '" + path + "' does not exist");
  std::string text;
  {
    std::ifstream in(path, std::ios::binary);
    text.assign(std::istreambuf_iterator<char>(in), {});
  }
  check_calibration_text(text, path);
  cv::FileStorage fs;
  // OpenCV's parser throws cv::Exception and, on some malformed files (found
  // by the fuzzer, tests/fuzz), std::length_error from inside.
  try {
    fs.open(path, cv::FileStorage::READ);
    check(fs.isOpened(), "cannot open calibration '" + path + "' as OpenCV YAML/XML");
    return parse_calibration(fs, path, overrides);
  } catch (const cv::Exception& e) {
    throw Error("cannot parse calibration '" + path + "' as OpenCV YAML: " + std::string(e.what()));
  } catch (const std::length_error&) {
    throw Error("cannot parse calibration '" + path + "' as OpenCV YAML (malformed)");
  }
}

Calibration calibration_from_yaml(const std::string& text, const std::string& name) {
  check_calibration_text(text, name);
  cv::FileStorage fs;
  try {
    fs.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    check(fs.isOpened(), "cannot parse calibration '" + name + "'");
    return parse_calibration(fs, name, {});
  } catch (const cv::Exception& e) {
    throw Error("cannot parse calibration '" + name + "': " + std::string(e.what()));
  } catch (const std::length_error&) {
    throw Error("cannot parse calibration '" + name + "' (malformed OpenCV YAML)");
  }
}

std::string calibration_to_yaml(const Calibration& c) {
  c.Check();
  cv::FileStorage fs(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
  write_device(fs, "camera", c.camera);
  write_device(fs, "projector", c.projector);
  fs << "phase_axis" << to_string(c.axis);
  fs << "fringe_count" << c.fringe_count;
  fs << "reference_plane"
     << std::vector<double>{c.reference_plane[0], c.reference_plane[1], c.reference_plane[2], c.reference_plane[3]};
  return fs.releaseAndGetString();
}

void save_calibration(const Calibration& c, const std::string& path) {
  write_file_atomic(path, calibration_to_yaml(c));
}

}  // namespace hsure::fpp
