#pragma once
// The virtual rig's renderer: ray casting from the camera at the sensor
// resolution (supersample x the output), projector visibility by shadow
// rays, Lambertian reflectance, the image formation of docs/method.md section 3,
// camera defocus, Poisson-Gaussian noise, saturation and 8-bit quantisation.
// Noise comes from a counter-based generator keyed by (scene seed, frame,
// pixel), so the frames do not depend on the thread count.
#include <opencv2/core.hpp>
#include <vector>

#include "data/rig.h"
#include "data/scene.h"

namespace hsure::data {

// Projector radiance images in [0, 1] after gamma and defocus: the HFCF, then
// the PSP frames of each frequency.
struct ProjectorImages {
  cv::Mat hfcf;
  std::vector<std::vector<cv::Mat>> psp;
};
ProjectorImages make_projector_images(const RigConfig& rig);

// Frames as the sensor records them (CV_8U, output size x supersample).
struct SensorFrames {
  cv::Mat hfcf;
  std::vector<std::vector<cv::Mat>> psp;  // [frequency][step]
};

// Exact maps from the geometry at the output pixel centres.
struct GroundTruth {
  std::vector<cv::Mat> phase;  // absolute phase per frequency, CV_32F, NaN where no projector light
  cv::Mat projector_coord;     // along the phase axis, CV_32F, NaN where no projector light
  cv::Mat height_mm;           // CV_32F, distance to the calibration's reference plane
  cv::Mat object_id;           // CV_8U object label (0 = reference plane), 255 = nothing hit
  cv::Mat shadow;              // CV_8U 1 where the projector cannot light the point
};

struct RenderOutput {
  SensorFrames frames;
  GroundTruth truth;
  // CV_8U at the output size: 1 where every supersample of the pixel sees a
  // lit surface point. Pixels at a shadow edge, lit only in part, get a PSP
  // label mixed from lit and dark samples and may have no truth at their
  // centre; the simulator excludes them from the composite mask.
  cv::Mat fully_lit;
};

// Where each sensor sample's light comes from (sensor resolution, CV_32F):
// projector coordinates, -1 where the sample is unlit, and the gain albedo *
// cos(incidence), 0 where unlit.
struct LightTransport {
  cv::Mat map_x, map_y, gain;
};

// One 8-bit sensor frame (sensor resolution) of a projector radiance image
// through the light transport: image formation, camera defocus,
// Poisson-Gaussian noise keyed by noise_key (one key per frame), saturation.
cv::Mat expose(const cv::Mat& radiance, const LightTransport& transport, const Radiometry& q,
               const SceneLighting& lighting, std::uint64_t noise_key);

// The projector's radiance for an 8-bit pattern (CV_32F in [0, 255]): gamma, then defocus.
cv::Mat projector_radiance(const cv::Mat& pattern_0_255, const Radiometry& q);

RenderOutput render_scene(const Scene& scene, const SceneLighting& lighting, const RigConfig& rig,
                          const fpp::Calibration& calib, const ProjectorImages& projector);

}  // namespace hsure::data
