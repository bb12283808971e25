#include "data/board.h"

#include <opencv2/aruco.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <filesystem>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <type_traits>

#include "data/render.h"
#include "fpp/image_io.h"
#include "util/atomic_file.h"
#include "util/config.h"
#include "util/hash.h"

namespace hsure::data {

BoardPattern parse_board_pattern(const std::string& s) {
  if (s == "chessboard") return BoardPattern::Chessboard;
  if (s == "circles") return BoardPattern::Circles;
  if (s == "asymmetric_circles") return BoardPattern::AsymmetricCircles;
  if (s == "charuco") return BoardPattern::Charuco;
  throw Error("board pattern '" + s + "' is not one of chessboard, circles, asymmetric_circles, charuco");
}

std::string to_string(BoardPattern p) {
  switch (p) {
    case BoardPattern::Chessboard:
      return "chessboard";
    case BoardPattern::Circles:
      return "circles";
    case BoardPattern::AsymmetricCircles:
      return "asymmetric_circles";
    case BoardPattern::Charuco:
      return "charuco";
  }
  return "?";
}

namespace {

bool squares(BoardPattern p) { return p == BoardPattern::Chessboard || p == BoardPattern::Charuco; }

}  // namespace

cv::Ptr<cv::aruco::Dictionary> aruco_dictionary(const std::string& name) {
  static const std::map<std::string, cv::aruco::PREDEFINED_DICTIONARY_NAME> names = {
      {"4x4_50", cv::aruco::DICT_4X4_50},   {"4x4_100", cv::aruco::DICT_4X4_100}, {"5x5_50", cv::aruco::DICT_5X5_50},
      {"5x5_100", cv::aruco::DICT_5X5_100}, {"6x6_50", cv::aruco::DICT_6X6_50},   {"6x6_250", cv::aruco::DICT_6X6_250}};
  const auto it = names.find(name);
  check(it != names.end(),
        "ArUco dictionary '" + name + "' is not one of 4x4_50, 4x4_100, 5x5_50, 5x5_100, 6x6_50, 6x6_250");
  return cv::aruco::getPredefinedDictionary(it->second);
}

namespace {

// Each marker of a dictionary as its (bits + 2)^2 cells, border included
// (CV_8U, 0 dark, 255 light), computed once per dictionary.
const std::vector<cv::Mat>& marker_cells(const std::string& dictionary) {
  static std::mutex lock;
  static std::map<std::string, std::vector<cv::Mat>> cache;
  const std::lock_guard<std::mutex> guard(lock);
  auto& cells = cache[dictionary];
  if (cells.empty()) {
    const auto dict = aruco_dictionary(dictionary);
    for (int id = 0; id < dict->bytesList.rows; ++id) {
      cv::Mat m;
      dict->drawMarker(id, dict->markerSize + 2, m, 1);
      cells.push_back(m);
    }
  }
  return cells;
}

}  // namespace

int BoardConfig::charuco_marker_id(int ix, int iy) const {
  // OpenCV's board has y downwards: its row yc = sy - 1 - iy. It numbers the
  // markers row by row from yc = 0, left to right; row yc has its markers in
  // the squares whose x has the other parity.
  const int sx = cols + 1, sy = rows + 1, row = sy - 1 - iy;
  const auto in_row = [](int yc, int before_x) { return yc % 2 == 0 ? before_x / 2 : (before_x + 1) / 2; };
  int id = 0;
  for (int yc = 0; yc < row; ++yc) id += in_row(yc, sx);
  return id + in_row(row, ix);
}

void BoardConfig::Check() const {
  const int min_features = squares(pattern) ? 3 : 2;
  check(cols >= min_features && rows >= min_features, "board cols and rows must be at least " +
                                                          std::to_string(min_features) + " (they are " +
                                                          std::to_string(cols) + " and " + std::to_string(rows) + ")");
  check(spacing_mm > 0 && std::isfinite(spacing_mm), "board spacing_mm must be positive");
  check(margin_mm >= 0 && std::isfinite(margin_mm), "board margin_mm must be >= 0");
  check(dark_albedo >= 0 && light_albedo <= 1 && dark_albedo < light_albedo,
        "board albedos must satisfy 0 <= dark_albedo < light_albedo <= 1");
  if (!squares(pattern))
    check(circle_diameter_mm > 0 && circle_diameter_mm < spacing_mm,
          "board circle_diameter_mm must be positive and smaller than spacing_mm (circles would touch)");
  if (pattern == BoardPattern::Charuco) {
    check(marker_ratio > 0 && marker_ratio < 1, "board marker_ratio must lie in (0, 1): a marker sits inside a square");
    const int markers = ((cols + 1) * (rows + 1)) / 2;
    const int available = aruco_dictionary(dictionary)->bytesList.rows;
    check(markers <= available, "a ChArUco board of " + std::to_string(cols + 1) + " x " + std::to_string(rows + 1) +
                                    " squares needs " + std::to_string(markers) + " markers but dictionary " +
                                    dictionary + " has " + std::to_string(available) + ": choose a larger one");
  }
}

namespace {

// Every key of a board file, once, in the file's order: f(key, field). The
// reader and the writer both walk it; tests/test_calib.cpp checks the docs
// table (docs/calibration.md) against the writer's keys.
template <class Board, class F>
void for_each_field(Board& b, F&& f) {
  f("pattern", b.pattern);
  f("cols", b.cols);
  f("rows", b.rows);
  f("spacing_mm", b.spacing_mm);
  f("circle_diameter_mm", b.circle_diameter_mm);
  f("dictionary", b.dictionary);
  f("marker_ratio", b.marker_ratio);
  f("margin_mm", b.margin_mm);
  f("dark_albedo", b.dark_albedo);
  f("light_albedo", b.light_albedo);
}

}  // namespace

BoardConfig BoardConfig::Load(const std::string& path, const std::vector<std::string>& overrides) {
  YamlMap m(load_yaml_with_overrides(path, overrides), "", path);
  BoardConfig b;
  for_each_field(b, [&](const char* key, auto& field) {
    if constexpr (std::is_same_v<std::decay_t<decltype(field)>, BoardPattern>) {
      std::string name = to_string(field);
      m.get(key, name);
      field = parse_board_pattern(name);
    } else {
      m.get(key, field);
    }
  });
  m.finish();
  try {
    b.Check();
  } catch (const Error& e) {
    throw Error("board '" + path + "': " + e.what());
  }
  return b;
}

std::string BoardConfig::ToYaml() const {
  YAML::Node n;
  for_each_field(*this, [&](const char* key, const auto& field) {
    if constexpr (std::is_same_v<std::decay_t<decltype(field)>, BoardPattern>)
      n[key] = to_string(field);
    else
      n[key] = field;
  });
  return yaml_text(n);
}

std::vector<cv::Point3f> BoardConfig::object_points() const {
  std::vector<cv::Point3f> p;
  const double s = spacing_mm;
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      const double x = pattern == BoardPattern::AsymmetricCircles ? (2 * j + i % 2) * s : j * s;
      // OpenCV numbers ChArUco corners from the top row (its y is downwards).
      const double y = pattern == BoardPattern::Charuco ? (rows - 1 - i) * s : i * s;
      p.emplace_back(static_cast<float>(x), static_cast<float>(y), 0.f);
    }
  return p;
}

cv::Rect2d BoardConfig::extent() const {
  const double s = spacing_mm, m = margin_mm;
  if (squares(pattern)) return {-s - m, -s - m, (cols + 1) * s + 2 * m, (rows + 1) * s + 2 * m};
  const double r = 0.5 * circle_diameter_mm;
  const double width = (pattern == BoardPattern::AsymmetricCircles ? 2 * (cols - 1) + 1 : cols - 1) * s;
  return {-r - m, -r - m, width + 2 * (r + m), (rows - 1) * s + 2 * (r + m)};
}

double BoardConfig::albedo(double x, double y) const {
  const double s = spacing_mm;
  if (squares(pattern)) {
    const double a = std::floor(x / s) + 1, b = std::floor(y / s) + 1;
    const bool on_squares = a >= 0 && a <= cols && b >= 0 && b <= rows;
    if (!on_squares) return light_albedo;
    // ChArUco: OpenCV's dark squares are those whose x and row yc (counted
    // from the top) have the same parity.
    const double row = pattern == BoardPattern::Charuco ? rows - b : b;
    if (static_cast<long>(a + row) % 2 == 0) return dark_albedo;
    if (pattern == BoardPattern::Chessboard) return light_albedo;
    // The marker centred in this light square, its image's top row at the largest y.
    const double side = marker_ratio * s, inset = 0.5 * (s - side);
    const double u = (x + s - a * s - inset) / side, v = (b * s + inset + side - (y + s)) / side;
    if (u < 0 || u >= 1 || v < 0 || v >= 1) return light_albedo;
    const cv::Mat& cells = marker_cells(dictionary).at(charuco_marker_id(static_cast<int>(a), static_cast<int>(b)));
    return cells.at<uchar>(static_cast<int>(v * cells.rows), static_cast<int>(u * cells.cols)) ? light_albedo
                                                                                               : dark_albedo;
  }
  const int i = static_cast<int>(std::lround(y / s));
  if (i < 0 || i >= rows) return light_albedo;
  const int shift = pattern == BoardPattern::AsymmetricCircles ? i % 2 : 0;
  const double step = pattern == BoardPattern::AsymmetricCircles ? 2 : 1;
  const int j = static_cast<int>(std::lround((x / s - shift) / step));
  if (j < 0 || j >= cols) return light_albedo;
  const double cx = (step * j + shift) * s, cy = i * s;
  return std::hypot(x - cx, y - cy) < 0.5 * circle_diameter_mm ? dark_albedo : light_albedo;
}

fpp::FringeSet fringes_along(const fpp::FringeSet& fringes, fpp::PhaseAxis axis) {
  fpp::FringeSet f = fringes;
  f.axis = axis;
  return f;
}

std::string calibration_frame_name(fpp::PhaseAxis axis, std::size_t frequency, std::size_t count, int step) {
  char name[64];
  std::snprintf(name, sizeof name, "%s/%s_%02d.png", fpp::to_string(axis).c_str(),
                fpp::FringeSet::frequency_name(frequency, count).c_str(), step);
  return name;
}

std::vector<NamedImage> calibration_patterns(const fpp::FringeSet& fringes) {
  fringes.CheckPhaseShifting();
  std::vector<NamedImage> out;
  out.push_back({"white.png", cv::Mat(fringes.projector_height, fringes.projector_width, CV_32F, cv::Scalar(255))});
  for (const auto axis : {fpp::PhaseAxis::Rows, fpp::PhaseAxis::Cols}) {
    const fpp::FringeSet f = fringes_along(fringes, axis);
    for (std::size_t i = 0; i < f.num_frequencies(); ++i) {
      const auto frames = fpp::render_psp(f, i);
      for (std::size_t m = 0; m < frames.size(); ++m)
        out.push_back({calibration_frame_name(axis, i, f.num_frequencies(), static_cast<int>(m)), frames[m]});
    }
  }
  return out;
}

namespace {

bool in_image(const cv::Point2d& p, const cv::Size& size, double margin) {
  return p.x >= margin && p.y >= margin && p.x <= size.width - 1 - margin && p.y <= size.height - 1 - margin;
}

// The board seen whole by both devices and facing both.
bool pose_is_usable(const BoardConfig& board, const BoardPose& pose, const fpp::Calibration& calib) {
  const cv::Rect2d e = board.extent();
  const cv::Vec3d n = pose.R * cv::Vec3d(0, 0, 1);
  const cv::Vec3d centre = pose.R * cv::Vec3d(e.x + 0.5 * e.width, e.y + 0.5 * e.height, 0) + pose.t;
  if (n.dot(calib.camera.centre() - centre) <= 0 || n.dot(calib.projector.centre() - centre) <= 0) return false;
  for (const double x : {e.x, e.x + e.width})
    for (const double y : {e.y, e.y + e.height}) {
      const cv::Vec3d X = pose.R * cv::Vec3d(x, y, 0) + pose.t;
      if (!in_image(calib.camera.project(X), calib.camera.size, 2) ||
          !in_image(calib.projector.project(X), calib.projector.size, 2))
        return false;
    }
  return true;
}

}  // namespace

std::vector<BoardPose> random_board_poses(const BoardConfig& board, const fpp::Calibration& calib, int count,
                                          std::uint64_t seed, double max_tilt_deg) {
  board.Check();
  check(count >= 1, "the number of board poses must be at least 1");
  std::mt19937_64 rng(mix64(seed ^ 0xb0a4dULL));
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const cv::Rect2d e = board.extent();
  const cv::Vec3d local_centre(e.x + 0.5 * e.width, e.y + 0.5 * e.height, 0);
  // The camera's field on the reference plane, half width.
  const double half_field = 0.5 * calib.camera.size.width * std::abs(calib.camera.centre()[2]) / calib.camera.K(0, 0);
  std::vector<BoardPose> poses;
  for (int attempt = 0; attempt < 2000 * count && static_cast<int>(poses.size()) < count; ++attempt) {
    // As a careful user poses a board: tilted by half the largest tilt or
    // more, the tilt directions spread evenly around the circle.
    const double tilt = max_tilt_deg * M_PI / 180.0 * (0.5 + 0.5 * unit(rng));
    const double azimuth = 2 * M_PI * (static_cast<double>(poses.size()) + unit(rng)) / count;
    const double turn = (40.0 * unit(rng) - 20.0) * M_PI / 180.0;
    cv::Matx33d tilt_R, turn_R;
    cv::Rodrigues(cv::Vec3d(std::cos(azimuth), std::sin(azimuth), 0) * tilt, tilt_R);
    cv::Rodrigues(cv::Vec3d(0, 0, turn), turn_R);
    BoardPose p;
    p.R = tilt_R * turn_R;
    // Off-centre by up to 30% of the field and 10% nearer or farther than
    // the reference plane: different distances are what separate focal
    // length from distance.
    const double depth = 0.1 * std::abs(calib.camera.centre()[2]) * (2 * unit(rng) - 1);
    const cv::Vec3d centre(0.3 * half_field * (2 * unit(rng) - 1), 0.3 * half_field * (2 * unit(rng) - 1), depth);
    p.t = centre - p.R * local_centre;
    if (pose_is_usable(board, p, calib)) poses.push_back(p);
  }
  check(static_cast<int>(poses.size()) == count,
        "found only " + std::to_string(poses.size()) + " of " + std::to_string(count) +
            " board poses seen whole by the camera and the projector: the board is too large for the rig's field "
            "(make spacing_mm or margin_mm smaller, or the tilt smaller)");
  return poses;
}

std::vector<NamedImage> calibration_radiance(const RigConfig& rig) {
  std::vector<NamedImage> out;
  for (const auto& p : calibration_patterns(rig.fringes))
    out.push_back({p.name, projector_radiance(p.image, rig.radiometry)});
  return out;
}

cv::Mat_<cv::Vec3d> camera_rays(const fpp::Calibration& calib, int supersample) {
  const int S = supersample;
  const cv::Size sensor_size(calib.camera.size.width * S, calib.camera.size.height * S);
  // The sample positions in pixels, then normalised image coordinates
  // (undistorted, as data/render.cpp's camera rays, where there is a lens).
  std::vector<cv::Point2d> points;
  points.reserve(static_cast<std::size_t>(sensor_size.area()));
  for (int j = 0; j < sensor_size.height; ++j)
    for (int i = 0; i < sensor_size.width; ++i) points.emplace_back((i + 0.5) / S - 0.5, (j + 0.5) / S - 0.5);
  const bool lens = calib.camera.has_distortion();
  if (lens)
    cv::undistortPoints(std::vector<cv::Point2d>(points), points, cv::Mat(calib.camera.K), calib.camera.dist,
                        cv::noArray(), cv::noArray(),
                        cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 50, 1e-12));
  const cv::Matx33d to_world = calib.camera.R.t(), pixel_to_world = to_world * calib.camera.K.inv();
  cv::Mat_<cv::Vec3d> rays(sensor_size);
  for (int j = 0; j < sensor_size.height; ++j)
    for (int i = 0; i < sensor_size.width; ++i) {
      const cv::Point2d& p = points[static_cast<std::size_t>(j) * sensor_size.width + i];
      rays(j, i) = cv::normalize((lens ? to_world : pixel_to_world) * cv::Vec3d(p.x, p.y, 1.0));
    }
  return rays;
}

std::vector<NamedImage> render_board_captures(const BoardConfig& board, const BoardPose& pose, const RigConfig& rig,
                                              const fpp::Calibration& calib, const std::vector<NamedImage>& radiance,
                                              const cv::Mat_<cv::Vec3d>& rays, std::uint64_t seed) {
  board.Check();
  const Radiometry& q = rig.radiometry;
  const int S = q.supersample;
  const cv::Size out_size = calib.camera.size, sensor_size(out_size.width * S, out_size.height * S);
  const cv::Vec3d o = calib.camera.centre(), proj_centre = calib.projector.centre();
  const cv::Vec3d n = pose.R * cv::Vec3d(0, 0, 1);
  const cv::Rect2d e = board.extent();
  const cv::Size proj_size = calib.projector.size;
  check(rays.size() == sensor_size, "render_board_captures: the rays are not of this camera's sensor samples");

  LightTransport lt{cv::Mat(sensor_size, CV_32F, cv::Scalar(-1)), cv::Mat(sensor_size, CV_32F, cv::Scalar(-1)),
                    cv::Mat(sensor_size, CV_32F, cv::Scalar(0))};
  cv::parallel_for_(cv::Range(0, sensor_size.height), [&](const cv::Range& r) {
    for (int j = r.start; j < r.end; ++j)
      for (int i = 0; i < sensor_size.width; ++i) {
        const cv::Vec3d& d = rays(j, i);
        const double along = n.dot(d);
        if (std::abs(along) < 1e-12) continue;
        const double t = n.dot(pose.t - o) / along;
        if (t <= 0) continue;
        const cv::Vec3d X = o + t * d;
        const cv::Vec3d local = pose.R.t() * (X - pose.t);
        if (!e.contains(cv::Point2d(local[0], local[1]))) continue;
        cv::Vec3d l = proj_centre - X;
        l /= cv::norm(l);
        // Lit only when the projector is on the camera's side of the board.
        if ((n.dot(o - X) > 0) != (n.dot(l) > 0)) continue;
        const cv::Point2d p = calib.projector.project(X);
        if (p.x < 0 || p.y < 0 || p.x > proj_size.width - 1 || p.y > proj_size.height - 1) continue;
        lt.map_x.at<float>(j, i) = static_cast<float>(p.x);
        lt.map_y.at<float>(j, i) = static_cast<float>(p.y);
        lt.gain.at<float>(j, i) = static_cast<float>(board.albedo(local[0], local[1]) * std::abs(n.dot(l)));
      }
  });
  std::vector<NamedImage> out;
  std::uint64_t frame = 0;
  for (const auto& pattern : radiance) {
    const cv::Mat sensor = expose(pattern.image, lt, q, SceneLighting{}, mix64(seed ^ mix64(0xca1bULL + frame++)));
    cv::Mat image;
    cv::resize(sensor, image, out_size, 0, 0, cv::INTER_AREA);
    out.push_back({pattern.name, image});
  }
  return out;
}

void export_calibration_patterns(const fpp::FringeSet& fringes, const std::string& out_dir) {
  for (const auto& p : calibration_patterns(fringes)) {
    const std::filesystem::path path = std::filesystem::path(out_dir) / p.name;
    std::filesystem::create_directories(path.parent_path());
    fpp::write_png8(path.string(), p.image);
  }
}

void simulate_board_captures(const RigConfig& rig, const BoardConfig& board, int count, std::uint64_t seed,
                             double max_tilt_deg, const std::string& out_dir, const std::string& calibration_path) {
  rig.Check();
  const fpp::Calibration calib = rendering_calibration(rig, calibration_path);
  // pose_00 lies flat on the reference plane, centred, as a user lays the
  // board on the measuring table first: its plane becomes the reference.
  BoardPose flat;
  const cv::Rect2d e = board.extent();
  flat.t = -cv::Vec3d(e.x + 0.5 * e.width, e.y + 0.5 * e.height, 0);
  check(pose_is_usable(board, flat, calib), "the board does not fit the rig's field lying flat and centred");
  std::vector<BoardPose> poses{flat};
  if (count > 1)
    for (const auto& p : random_board_poses(board, calib, count - 1, seed, max_tilt_deg)) poses.push_back(p);
  const auto radiance = calibration_radiance(rig);
  const auto rays = camera_rays(calib, rig.radiometry.supersample);
  nlohmann::json record = nlohmann::json::array();
  for (std::size_t k = 0; k < poses.size(); ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "pose_%02zu", k);
    const std::filesystem::path dir = std::filesystem::path(out_dir) / name;
    for (const auto& image :
         render_board_captures(board, poses[k], rig, calib, radiance, rays, mix64(seed ^ mix64(k + 1)))) {
      std::filesystem::create_directories((dir / image.name).parent_path());
      fpp::write_png8((dir / image.name).string(), image.image);
    }
    nlohmann::json R = nlohmann::json::array();
    for (int r = 0; r < 3; ++r) R.push_back({poses[k].R(r, 0), poses[k].R(r, 1), poses[k].R(r, 2)});
    record.push_back({{"pose", name}, {"R", R}, {"t", {poses[k].t[0], poses[k].t[1], poses[k].t[2]}}});
  }
  write_file_atomic(out_dir + "/poses.json", record.dump(2) + "\n");
  write_file_atomic(out_dir + "/truth.yaml", fpp::calibration_to_yaml(calib));
  write_file_atomic(out_dir + "/board.yaml", board.ToYaml());
  write_file_atomic(out_dir + "/rig.yaml", rig.ToYaml());
}

}  // namespace hsure::data
