// Fuzz harness of the image, point-cloud and YAML readers: bytes as a PNG,
// TIFF or PGM frame (fpp::read_image, read_gray_float), a PLY cloud
// (fpp::read_ply) or a calibration, rig or scene file (fpp::load_calibration,
// data::RigConfig::Load, data::SceneConfig::Load).
// A file is read or refused with hsure::Error; anything else is a finding.
#include <cstdint>
#include <fstream>

#include "data/rig.h"
#include "data/scene.h"
#include "fpp/calibration.h"
#include "fpp/image_io.h"
#include "fpp/ply.h"
#include "fuzz_input.h"
#include "util/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace hsure;
  fuzz::ByteReader in(data, size);
  const int kind = in.pick(7);
  static const char* names[] = {"frame.png", "frame.tif",   "frame.pgm", "calibration.yaml",
                                "rig.yaml",  "scenes.yaml", "cloud.ply"};
  const std::string path = (fuzz::scratch_dir() / names[kind]).string();
  std::ofstream(path, std::ios::binary | std::ios::trunc) << in.rest();
  try {
    switch (kind) {
      case 0:
      case 1:
      case 2:
        fpp::read_image(path);
        fpp::read_gray_float(path);
        break;
      case 3:
        fpp::load_calibration(path);
        break;
      case 4:
        data::RigConfig::Load(path);
        break;
      case 6:
        fpp::read_ply(path);
        break;
      default:
        data::SceneConfig::Load(path);
        break;
    }
  } catch (const Error&) {
  }
  return 0;
}
