#pragma once
// A calibration board (board.yaml, docs/calibration.md), the projector
// sequence that calibration captures per board pose, and the virtual rig's
// captures of a board, so that every step of hsure-calib can be tested
// against the rig's exact geometry.
//
// Capture layout, one folder per pose, each image under the name its
// projector image has in `hsure-data pattern --calibration`:
//   white.png                  the projector all white (the board's features are found here)
//   rows/<freq>_<mm>.png       phase-shifted fringes whose phase encodes the projector row
//   cols/<freq>_<mm>.png       the same along the projector columns
// with the rig's fringe counts, phase steps and unwrapping along each axis.
#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "data/rig.h"

namespace cv::aruco {
class Dictionary;
}

namespace hsure::data {

enum class BoardPattern { Chessboard, Circles, AsymmetricCircles, Charuco };
// "chessboard" | "circles" | "asymmetric_circles" | "charuco"
BoardPattern parse_board_pattern(const std::string& s);
std::string to_string(BoardPattern p);

struct BoardConfig {
  BoardPattern pattern = BoardPattern::Chessboard;
  // Chessboard and ChArUco: inner corners per row and per column (a ChArUco
  // board of cols + 1 by rows + 1 squares). Circle grids: circles per row
  // and rows of circles (OpenCV's pattern size).
  int cols = 7, rows = 5;
  // Chessboard and ChArUco: the side of a square. Circles: the distance
  // between neighbouring centres of a row (asymmetric: between a circle and
  // the next one of the same row is twice this, OpenCV's convention).
  double spacing_mm = 1.8;
  double circle_diameter_mm = 0.9;
  // ChArUco: the ArUco dictionary of the markers in the light squares
  // (OpenCV's predefined 4x4_50, 4x4_100, 5x5_50, 5x5_100, 6x6_50, 6x6_250)
  // and a marker's side as a fraction of a square's. The corners between
  // squares are the features; the markers name them, so a board that is only
  // partly in view, or partly shadowed, still gives the corners it shows.
  std::string dictionary = "4x4_50";
  double marker_ratio = 0.7;
  double margin_mm = 1.8;  // light border around the outermost features' squares or circles
  double dark_albedo = 0.15, light_albedo = 0.85;

  void Check() const;
  static BoardConfig Load(const std::string& path, const std::vector<std::string>& overrides = {});
  std::string ToYaml() const;
  cv::Size pattern_size() const { return {cols, rows}; }
  // Feature centres on the board plane (z = 0, mm) in the order OpenCV's
  // detectors return them (ChArUco: indexed by OpenCV's corner ids).
  std::vector<cv::Point3f> object_points() const;
  // ChArUco: the id of the marker in square (ix, iy) of the board (squares
  // counted from the board's corner at x = y = -spacing_mm, y up; a light
  // square), as OpenCV's CharucoBoard numbers its markers (whose frame has
  // y down: its top row is iy = rows).
  int charuco_marker_id(int ix, int iy) const;
  // The printed area [x0, x1) x [y0, y1) in board coordinates (mm).
  cv::Rect2d extent() const;
  double albedo(double x_mm, double y_mm) const;
};

// OpenCV's predefined ArUco dictionary of that name (BoardConfig::dictionary).
cv::Ptr<cv::aruco::Dictionary> aruco_dictionary(const std::string& name);

struct NamedImage {
  std::string name;  // relative path, e.g. "rows/high_03.png"
  cv::Mat image;
};

// The fringe set with its phase along `axis` (counts and steps unchanged).
fpp::FringeSet fringes_along(const fpp::FringeSet& fringes, fpp::PhaseAxis axis);
// "white.png" and "<rows|cols>/<freq>_<mm>.png".
std::string calibration_frame_name(fpp::PhaseAxis axis, std::size_t frequency, std::size_t count, int step);
// The projector images of the calibration sequence, CV_32F in [0, 255] at projector resolution.
std::vector<NamedImage> calibration_patterns(const fpp::FringeSet& fringes);

// Board -> world: X = R x + t.
struct BoardPose {
  cv::Matx33d R = cv::Matx33d::eye();
  cv::Vec3d t = {0, 0, 0};
};

// Random poses near the reference plane (off centre by up to 30% of the
// field, up to 10% nearer or farther), tilted by 50-100% of max_tilt_deg
// about axes spread evenly around the circle and turned in plane by up to
// 20 degrees, each keeping the
// whole printed area in the camera's view and the projector's field and
// facing both. Throws when the board cannot be placed (too large for the field).
std::vector<BoardPose> random_board_poses(const BoardConfig& board, const fpp::Calibration& calib, int count,
                                          std::uint64_t seed, double max_tilt_deg = 30.0);

// The projector's radiance for each image of the calibration sequence
// (render.h's projector_radiance of calibration_patterns()): computed once,
// shared by every pose.
std::vector<NamedImage> calibration_radiance(const RigConfig& rig);

// The world direction of each sensor sample's camera ray (supersample x
// supersample per pixel), through the lens where the calibration has
// distortion: computed once, shared by every pose.
cv::Mat_<cv::Vec3d> camera_rays(const fpp::Calibration& calib, int supersample);

// The calibration sequence of one pose as the rig's camera records it:
// CV_8U at camera resolution, named as in calibration_patterns(). The rays
// that miss the board see only the ambient light.
// rays: camera_rays(calib, rig.radiometry.supersample).
std::vector<NamedImage> render_board_captures(const BoardConfig& board, const BoardPose& pose, const RigConfig& rig,
                                              const fpp::Calibration& calib, const std::vector<NamedImage>& radiance,
                                              const cv::Mat_<cv::Vec3d>& rays, std::uint64_t seed);

// `hsure-data pattern --calibration`: calibration_patterns() as 8-bit PNGs under out_dir.
void export_calibration_patterns(const fpp::FringeSet& fringes, const std::string& out_dir);

// `hsure-data board`: the board captured by the virtual rig lying flat on
// the reference plane (pose_00), then at count - 1 random poses, in the
// capture layout above (out_dir/pose_NN/...), with what
// hsure-calib must recover beside them: truth.yaml (the calibration
// rendered with, world frame) and poses.json (each pose's R and t, board to
// world), and the board and rig files used.
// With calibration_path, the rig is that calibration instead (lens
// distortion included; data::rendering_calibration), so that distortion
// has a truth to be recovered against.
void simulate_board_captures(const RigConfig& rig, const BoardConfig& board, int count, std::uint64_t seed,
                             double max_tilt_deg, const std::string& out_dir, const std::string& calibration_path = "");

}  // namespace hsure::data
