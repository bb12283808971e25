// Fuzz harness of the dataset reader (data::DatasetReader and hsure-data
// inspect): a generated, possibly damaged dataset file must be read or
// refused with hsure::Error; anything else escaping is a finding.
#include <algorithm>
#include <cstdint>

#include "data/dataset.h"
#include "data/inspect.h"
#include "layouts.h"
#include "util/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace hsure;
  fuzz::ByteReader in(data, size);
  const int mode = in.pick(4);  // 0, 1: as generated; 2: damaged bytes; 3: no truth group
  const std::string path = (fuzz::scratch_dir() / "dataset.h5").string();
  const fuzz::Sizes sizes = fuzz::read_sizes(in);
  auto maps = fuzz::dataset_maps();
  if (mode == 3) maps.resize(maps.size() - 5);
  fuzz::write_h5(path, in, sizes, maps, fuzz::dataset_attrs(sizes));
  if (mode == 2) fuzz::damage_file(path, in);
  try {
    const data::DatasetReader r(path);
    for (int s = 0; s < std::min(r.size(), 3); ++s) {
      r.labels(s);
      if (r.info().has_truth) r.truth(s);
      r.seed(s);
      r.scene_json(s);
    }
    r.frequency_index("high");
  } catch (const Error&) {
  }
  try {
    data::format_inspection(data::inspect_dataset(path));
  } catch (const Error&) {
  }
  return 0;
}
