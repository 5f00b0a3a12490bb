// End to end on the simulator's ground truth: simulate → map (known poses) → tiles → eval.
#include <gtest/gtest.h>

#include <filesystem>

#include "app/sim/simulate.h"
#include "app/pipeline/known_poses.h"
#include "app/eval/raster_eval.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

TEST(Map, SimulatedFlightFromTruePosesGivesAGeoreferencedMosaic) {
  const std::string root = testing::MakeTempDir("map");
  SimulateArgs sim;
  sim.out_dir = root + "/flight";
  sim.sets = {"flight.duration_s=8", "flight.lane_length_m=120", "world.margin_m=20",
              "flight.fps=5", "gps.formats=[csv]"};
  ASSERT_EQ(RunSimulate(sim), 0);

  MapArgs map;
  map.input = sim.out_dir;
  map.out_dir = root + "/session";
  map.gsd_m = 0.2;
  ASSERT_EQ(RunMap(map, DefaultAppConfig()), 0);
  EXPECT_TRUE(fs::exists(map.out_dir + "/mosaic.vrt"));
  EXPECT_TRUE(fs::exists(map.out_dir + "/keyframes.csv"));
  EXPECT_TRUE(fs::is_directory(map.out_dir + "/tiles/L2"));  // 0.05 · 2^2 = 0.2 m

  MosaicEvalOptions options;
  const MosaicEval e = EvaluateMosaic(map.out_dir + "/mosaic.vrt", sim.out_dir + "/truth/ortho.tif", options);
  EXPECT_LT(e.abs_shift_m, 0.05) << "true poses: the mosaic sits where the truth is";
  EXPECT_GT(e.psnr_db, 22.0) << "at 0.2 m against a 0.1 m truth";
  EXPECT_GT(e.ssim, 0.6);
  EXPECT_GT(e.coverage_fraction, 0.4);  // the truth ortho is the footprints' bounding box
  EXPECT_LT(e.seam_score, 1.3) << "tile borders are not visible";

  ExportArgs exp;
  exp.session_dir = map.out_dir;
  ASSERT_EQ(RunExport(exp), 0);
  EXPECT_TRUE(fs::exists(map.out_dir + "/mosaic.tif"));
}

TEST(Map, RefusesInputWithoutPoses) {
  const std::string dir = testing::MakeTempDir("map");
  MapArgs map;
  map.input = dir;
  map.out_dir = dir + "/session";
  EXPECT_THROW(RunMap(map, DefaultAppConfig()), InputError);
}

}  // namespace
}  // namespace orthofuse
