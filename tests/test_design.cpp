#include <gtest/gtest.h>

#include "data/rig.h"
#include "fpp/design.h"
#include "util/error.h"

using namespace hsure;
using namespace hsure::fpp;

namespace {
const std::string kConfigs = HSURE_SOURCE_DIR "/configs/rigs/";

bool any_failure_contains(const DesignReport& r, const std::string& what) {
  for (const auto& f : r.failures)
    if (f.find(what) != std::string::npos) return true;
  return false;
}
}  // namespace

TEST(Design, ShippedRigsPass) {
  for (const char* name : {"paper.yaml", "cpu-128.yaml"}) {
    const auto rig = data::RigConfig::Load(kConfigs + name);
    const DesignReport r = analyse_design(rig.fringes, rig.sampling);
    EXPECT_TRUE(r.ok()) << name << ": " << (r.failures.empty() ? "" : r.failures[0]);
    EXPECT_GE(r.finest_period_camera_px, kMinCameraPeriodPx);
    for (const auto& g : r.groups) {
      EXPECT_GE(g.gap_to_other_groups_bins, kMinLobeGapBins) << name << " " << g.name;
      EXPECT_LT(g.crosstalk_db, kMaxCrosstalkDb) << name << " " << g.name;
    }
  }
}

TEST(Design, PaperRigFiguresAreTheAnalyticOnes) {
  const auto rig = data::RigConfig::Load(kConfigs + "paper.yaml");
  const DesignReport r = analyse_design(rig.fringes, rig.sampling);
  ASSERT_EQ(r.groups.size(), 3u);
  EXPECT_DOUBLE_EQ(r.p_min_projector_px, 2.0);
  EXPECT_NEAR(r.groups[0].carrier_cycles_per_px, 0.25, 1e-12);
  EXPECT_NEAR(r.groups[0].modulation_cycles_per_px, 64.0 / 1140.0, 1e-12);
  // Finest lobe: 1 / |(1/4, 64/1140)|.
  EXPECT_NEAR(r.finest_period_camera_px, 1.0 / std::hypot(0.25, 64.0 / 1140.0), 1e-9);
  // Mid and low carriers 1/6 and 1/9 are 912/18 bins apart.
  EXPECT_NEAR(r.groups[1].gap_to_other_groups_bins, 912.0 / 18.0, 1e-6);
}

TEST(Design, AliasedCarrierSetIsRejectedWithTheFailedBound) {
  // Camera and projector pitches are equal in this rig: a 1.6 px carrier is
  // 0.625 cycles per camera pixel, under both the p_min and the 3 px bounds.
  auto rig = data::RigConfig::Load(kConfigs + "cpu-128.yaml");
  rig.fringes.carrier_periods_px = {1.6, 6, 8};
  const DesignReport fine_period = analyse_design(rig.fringes, rig.sampling);
  EXPECT_FALSE(fine_period.ok());
  EXPECT_TRUE(any_failure_contains(fine_period, "camera sampling bound"));
  EXPECT_TRUE(any_failure_contains(fine_period, "p_min bound"));

  // 1.25 px carrier = 0.8 cyc/px, aliases to -0.2 = the mirror of the 5 px carrier.
  rig.fringes.carrier_periods_px = {1.25, 5, 10};
  const DesignReport aliased = analyse_design(rig.fringes, rig.sampling);
  EXPECT_TRUE(any_failure_contains(aliased, "lobe separation bound"));
  EXPECT_TRUE(any_failure_contains(aliased, "measured crosstalk bound"));
  EXPECT_NEAR(aliased.groups[0].carrier_cycles_per_px, -0.2, 1e-12);
  try {
    require_valid_design(aliased);
    FAIL() << "expected rejection";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("below the 4 bins needed by"), std::string::npos) << e.what();
  }
}

TEST(Design, OverlappingCarriersAreRejectedEvenWhenSampledWell) {
  auto rig = data::RigConfig::Load(kConfigs + "cpu-128.yaml");
  rig.fringes.carrier_periods_px = {6.0, 6.2, 10};  // 128/6 - 128/6.2 = 0.69 bins apart
  const DesignReport r = analyse_design(rig.fringes, rig.sampling);
  EXPECT_TRUE(any_failure_contains(r, "lobe separation bound"));
  EXPECT_FALSE(any_failure_contains(r, "camera sampling bound"));
  EXPECT_NEAR(r.groups[0].gap_to_other_groups_bins, 128.0 / 6.0 - 128.0 / 6.2, 1e-6);
}

TEST(Design, PMinTermsFollowTheArticle) {
  auto rig = data::RigConfig::Load(kConfigs + "cpu-128.yaml");
  rig.sampling.camera_pitch_mm = 0.36;         // 2 dx_c / dx_p = 4
  rig.sampling.mtf_cycles_per_mm = 1.0;        // 1 / (0.18 * 1) = 5.56 px
  rig.sampling.max_phase_gradient = 2 * M_PI;  // 3 px
  const DesignReport r = analyse_design(rig.fringes, rig.sampling);
  EXPECT_DOUBLE_EQ(r.p_term_camera_nyquist, 4.0);
  EXPECT_NEAR(*r.p_term_mtf, 1.0 / 0.18, 1e-12);
  EXPECT_NEAR(*r.p_term_phase_gradient, 3.0, 1e-12);
  EXPECT_NEAR(r.p_min_projector_px, 1.0 / 0.18, 1e-12);
  EXPECT_TRUE(any_failure_contains(r, "p_min bound: the finest carrier period 4 projector px is below p_min = 5.56"));
}
