// Fuzz harness of the prediction reader and of the evaluation that reads a
// prediction beside its dataset (infer::PredictionReader, eval::evaluate and
// eval::fit_recalibration): hostile files are read or refused with
// hsure::Error; anything else escaping is a finding.
#include <algorithm>
#include <cstdint>

#include "data/dataset.h"
#include "eval/evaluate.h"
#include "infer/prediction.h"
#include "layouts.h"
#include "util/error.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace hsure;
  fuzz::ByteReader in(data, size);
  const int mode = in.pick(4);  // 0, 1: as generated; 2: damaged prediction bytes; 3: another frame size
  const auto dir = fuzz::scratch_dir();
  const std::string dataset = (dir / "dataset.h5").string(), pred = (dir / "prediction.h5").string();
  fuzz::Sizes sizes;
  {
    fuzz::ByteReader valid(nullptr, 0);  // the dataset as our writer makes it
    fuzz::write_h5(dataset, valid, sizes, fuzz::dataset_maps(), fuzz::dataset_attrs(sizes));
  }
  fuzz::Sizes p = fuzz::read_sizes(in);
  p.S = std::min(p.S, sizes.S);
  if (mode != 3) p.H = sizes.H, p.W = sizes.W, p.F = sizes.F;
  fuzz::write_h5(pred, in, p, fuzz::prediction_maps(), fuzz::prediction_attrs(dataset, in));
  if (mode == 2) fuzz::damage_file(pred, in);
  try {
    const infer::PredictionReader r(pred);
    for (int row = 0; row < std::min(r.size(), 3); ++row) {
      r.scene_index(row);
      r.map("/height_mm", row);
      r.mask(row);
      for (int f = 0; f < r.frequencies(); ++f) {
        r.map("/phase_abs", row, f);
        r.order(row, f);
      }
    }
  } catch (const Error&) {
  }
  try {
    eval::EvalRequest q;
    q.predictions = {{"fuzz", pred}};
    q.data = dataset;
    q.out = (dir / "report").string();
    eval::evaluate(q);
  } catch (const Error&) {
  }
  try {
    eval::fit_recalibration(pred, dataset);
  } catch (const Error&) {
  }
  return 0;
}
