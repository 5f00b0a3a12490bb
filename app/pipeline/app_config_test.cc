#include "app/pipeline/app_config.h"

#include <gtest/gtest.h>

#include <cstdlib>

#include "core/base/input_error.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

std::string SourceDir() {
  const char* dir = std::getenv("ORTHOFUSE_SOURCE_DIR");
  return dir != nullptr ? dir : ".";
}

std::string ErrorOf(const std::string& yaml) {
  const std::string path = testing::WriteFile(testing::MakeTempDir("cfg") + "/c.yaml", yaml);
  try {
    LoadAppConfig(path);
  } catch (const InputError& e) {
    const std::string what = e.what();
    return what.substr(what.find("c.yaml"));
  }
  return "";
}

// config/default.yaml documents the defaults: loading it must give exactly the built-in ones.
TEST(AppConfig, DefaultYamlMatchesBuiltInDefaults) {
  const AppConfig file = LoadAppConfig(SourceDir() + "/config/default.yaml");
  const AppConfig built_in = DefaultAppConfig();
  EXPECT_EQ(file.frames.stride, built_in.frames.stride);
  EXPECT_EQ(file.frames.start_s, built_in.frames.start_s);
  EXPECT_EQ(file.frames.end_s, built_in.frames.end_s);
  EXPECT_EQ(file.frames.max_frames, built_in.frames.max_frames);
  EXPECT_EQ(file.gps.nmea_require_checksum, built_in.gps.nmea_require_checksum);
  EXPECT_EQ(file.gps.srt_clock, built_in.gps.srt_clock);
  EXPECT_EQ(file.gps.local_utc_offset_min, built_in.gps.local_utc_offset_min);
  EXPECT_EQ(file.gps.dji_altitude, built_in.gps.dji_altitude);
  EXPECT_EQ(file.gps.csv_alt_ref, built_in.gps.csv_alt_ref);
  EXPECT_EQ(file.gps.max_hacc_m, built_in.gps.max_hacc_m);
  EXPECT_EQ(file.map.crs, built_in.map.crs);
  EXPECT_EQ(file.camera.profile, built_in.camera.profile);
  EXPECT_EQ(file.blender.num_bands, built_in.blender.num_bands);
  EXPECT_EQ(file.blender.memory_budget_mb, built_in.blender.memory_budget_mb);
  EXPECT_EQ(file.blender.gain.enabled, built_in.blender.gain.enabled);
  EXPECT_EQ(file.blender.ortho.max_view_angle_deg, built_in.blender.ortho.max_view_angle_deg);
  EXPECT_EQ(file.pipeline.max_keyframe_overlap, built_in.pipeline.max_keyframe_overlap);
  EXPECT_EQ(file.frames.reverse, built_in.frames.reverse);
  EXPECT_EQ(file.sync.search_window_s, built_in.sync.search_window_s);
  EXPECT_EQ(file.sync.default_hacc_m, built_in.sync.default_hacc_m);
  EXPECT_EQ(file.sync.default_vacc_m, built_in.sync.default_vacc_m);
  EXPECT_EQ(file.sync.outlier_gate_m, built_in.sync.outlier_gate_m);
  EXPECT_EQ(file.sync.nadir_sigma_deg, built_in.sync.nadir_sigma_deg);
  EXPECT_EQ(file.slam.working_max_side, built_in.slam.working_max_side);
  EXPECT_EQ(file.slam.orb.num_features, built_in.slam.orb.num_features);
  EXPECT_EQ(file.slam.orb_init.num_features, built_in.slam.orb_init.num_features);
  EXPECT_EQ(file.slam.orb.num_levels, built_in.slam.orb.num_levels);
  EXPECT_EQ(file.slam.init_window_px, built_in.slam.init_window_px);
  EXPECT_EQ(file.slam.init.min_parallax_deg, built_in.slam.init.min_parallax_deg);
  EXPECT_EQ(file.slam.track_radius_px, built_in.slam.track_radius_px);
  EXPECT_EQ(file.slam.min_tracked_inliers, built_in.slam.min_tracked_inliers);
  EXPECT_EQ(file.slam.keyframe_tracked_ratio, built_in.slam.keyframe_tracked_ratio);
  EXPECT_EQ(file.slam.keyframe_max_interval_s, built_in.slam.keyframe_max_interval_s);
  EXPECT_EQ(file.slam.ba_window, built_in.slam.ba_window);
  EXPECT_EQ(file.slam.cull_keyframes, built_in.slam.cull_keyframes);
  EXPECT_EQ(file.slam.lost_frames_before_new_map, built_in.slam.lost_frames_before_new_map);
  EXPECT_EQ(file.slam.deterministic, built_in.slam.deterministic);
}

TEST(AppConfig, RejectsUnknownKeysWrongTypesAndRanges) {
  EXPECT_EQ(ErrorOf("frames:\n  strid: 2\n"), "c.yaml:2: unknown key 'frames.strid'");
  EXPECT_EQ(ErrorOf("blender:\n  bands: 5\n"), "c.yaml:2: unknown key 'blender.bands'");
  EXPECT_EQ(ErrorOf("blender:\n  num_bands: 9\n"),
            "c.yaml:2: key 'blender.num_bands': must be in [1, 8], is 9");
  EXPECT_EQ(ErrorOf("pipeline:\n  max_keyframe_overlap: 0\n"),
            "c.yaml:2: key 'pipeline.max_keyframe_overlap': must be in (0, 1]");
  EXPECT_EQ(ErrorOf("pipeline:\n  settle_keyframes: -1\n"),
            "c.yaml:2: key 'pipeline.settle_keyframes': must be >= 0");
  EXPECT_EQ(ErrorOf("sync:\n  nadir_sigma_deg: -1\n").rfind("c.yaml:2: key 'sync.nadir_sigma_deg': must be >= 0", 0), 0u)
      << ErrorOf("sync:\n  nadir_sigma_deg: -1\n");
  EXPECT_EQ(ErrorOf("slam:\n  x: 1\n"), "c.yaml:2: unknown key 'slam.x'");
  EXPECT_EQ(ErrorOf("slam:\n  features: 5\n"),
            "c.yaml:2: key 'slam.features': must be in [100, 20000]");
  EXPECT_EQ(ErrorOf("slam:\n  tracker: 1\n"), "c.yaml:2: unknown key 'slam.tracker'");
  EXPECT_EQ(ErrorOf("gps:\n  max_hacc_m: lots\n"),
            "c.yaml:2: key 'gps.max_hacc_m': expected a number, got 'lots'");
  EXPECT_EQ(ErrorOf("map:\n  crs: EPSG:4326\n"),
            "c.yaml:2: key 'map.crs': must be 'auto' or a UTM/UPS code EPSG:326zz, EPSG:327zz, "
            "EPSG:32661, EPSG:32761; got 'EPSG:4326'");
  const std::string stride = ErrorOf("frames:\n  stride: 0\n");
  EXPECT_EQ(stride.rfind("c.yaml:2: key 'frames.stride': ", 0), 0u) << stride;
}

TEST(AppConfig, MapCrs) {
  MapCrsOptions o;
  std::string why;
  EXPECT_TRUE(o.Check(&why));
  EXPECT_EQ(o.Epsg(), 0);
  o.crs = "EPSG:32756";
  EXPECT_TRUE(o.Check(&why));
  EXPECT_EQ(o.Epsg(), 32756);
  o.crs = "EPSG:32761";
  EXPECT_TRUE(o.Check(&why));
  o.crs = "EPSG:32600";
  EXPECT_FALSE(o.Check(&why));
}

TEST(AppConfig, CameraProfilesResolveByName) {
  const std::string path = ResolveCameraProfile("phantom3_village_960x540");
  EXPECT_NE(path.find("config/cameras/phantom3_village_960x540.yaml"), std::string::npos);
  try {
    ResolveCameraProfile("no_such_camera");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("dji_fc300s"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace orthofuse
