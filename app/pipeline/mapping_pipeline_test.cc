// MappingPipeline driven directly (no input files): frames rendered in memory by the
// simulator and its GPS fixes pushed, the georeference and tile events checked.
#include "app/pipeline/mapping_pipeline.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <mutex>
#include <set>

#include "app/sim/sim_world.h"
#include "core/geometry/camera_io.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

// Records every event (from the pipeline's threads).
struct Recorder {
  std::mutex mutex;
  std::vector<GeoreferenceEvent> georeferences;
  std::vector<TileEvent> tiles;
  std::vector<FootprintEvent> footprints;
  std::vector<TrackingEvent> tracking;
  int mosaic_started = 0;
  int progress = 0;
  void operator()(const PipelineEvent& e) {
    std::lock_guard<std::mutex> lock(mutex);
    if (auto* g = std::get_if<GeoreferenceEvent>(&e)) georeferences.push_back(*g);
    if (auto* t = std::get_if<TileEvent>(&e)) tiles.push_back(*t);
    if (auto* f = std::get_if<FootprintEvent>(&e)) footprints.push_back(*f);
    if (auto* t = std::get_if<TrackingEvent>(&e)) tracking.push_back(*t);
    if (std::holds_alternative<MosaicStartedEvent>(e)) ++mosaic_started;
    if (std::holds_alternative<ProgressEvent>(e)) ++progress;
  }
};

// Two lanes and a turn at 5 frames/s; GPS 5 Hz, 2 m / 4 m noise, t_vg = -1.3 s.
const std::vector<std::string> kShortFlight = {"flight.duration_s=36", "flight.lane_length_m=100", "flight.fps=5",
                                               "world.margin_m=60", "gps.t_vg_s=-1.3"};

TEST(MappingPipeline, PushedFramesAndFixesGiveTheGeoreferenceAndTiles) {
  const SimulatedWorld world(LoadScenario("", kShortFlight));
  const std::string session = testing::MakeTempDir("pipeline_push");
  AppConfig config = DefaultAppConfig();
  PipelineSetup setup;
  setup.camera = world.camera();
  setup.out_dir = session;
  setup.deterministic = true;
  setup.total_frames = static_cast<int64_t>(world.frames().size());
  setup.progress_every_frames = 50;
  Recorder recorder;
  MappingPipeline pipeline(config, setup);
  pipeline.AddListener([&](const PipelineEvent& e) { recorder(e); });
  // Fixes interleaved with the frames, as a live stream gives them: each fix once the video
  // has reached its time (t_g = t_v + t_vg).
  const std::vector<GpsFix>& fixes = world.gps().fixes;
  const TimestampNs t_vg = SecondsToNs(world.scenario().gps.t_vg_s);
  size_t next_fix = 0;
  for (size_t i = 0; i < world.frames().size(); ++i) {
    const Frame frame = world.FrameAt(i);
    while (next_fix < fixes.size() && fixes[next_fix].t_g_ns - t_vg <= frame.t_v_ns + SecondsToNs(2.0)) {
      pipeline.PushGpsFix(fixes[next_fix++]);
    }
    ASSERT_TRUE(pipeline.PushFrame(frame));
  }
  while (next_fix < fixes.size()) pipeline.PushGpsFix(fixes[next_fix++]);
  const PipelineResult r = pipeline.Finish();

  ASSERT_TRUE(r.georeferenced) << r.no_georeference_reason;
  EXPECT_NEAR(r.georeference.t_vg_s, -1.3, 0.1);
  EXPECT_EQ(r.frames, static_cast<int64_t>(world.frames().size()));
  // Every publication is an event, the last one the final georeference.
  ASSERT_FALSE(recorder.georeferences.empty());
  EXPECT_EQ(recorder.georeferences.back().version, r.georeference.version);
  EXPECT_NEAR(recorder.georeferences.back().t_vg_s, r.georeference.t_vg_s, 1e-12);
  EXPECT_EQ(recorder.mosaic_started, 1);
  EXPECT_GE(recorder.progress, 2);  // frame 50 and the final one
  ASSERT_FALSE(recorder.tracking.empty());
  // Tile events: each names a complete tile file of the session, versions counting up.
  ASSERT_FALSE(recorder.tiles.empty());
  std::set<std::string> paths;
  for (const TileEvent& t : recorder.tiles) {
    EXPECT_TRUE(fs::exists(t.path)) << t.path;
    EXPECT_EQ(t.path.rfind(session + "/tiles/", 0), 0u) << t.path;
    EXPECT_GE(t.version, 1);
    EXPECT_FALSE(t.bgra.empty());
    paths.insert(t.path);
  }
  EXPECT_EQ(static_cast<int64_t>(paths.size()), r.tiles);
  // A footprint per keyframe blended, in blend order.
  ASSERT_EQ(static_cast<int64_t>(recorder.footprints.size()), r.keyframes_in_mosaic);
  for (size_t i = 0; i < recorder.footprints.size(); ++i) EXPECT_EQ(recorder.footprints[i].order, static_cast<int64_t>(i));
  EXPECT_TRUE(fs::exists(session + "/mosaic.vrt"));
  EXPECT_TRUE(fs::exists(session + "/keyframes.csv"));
  EXPECT_TRUE(fs::exists(session + "/sync.json"));

  // The record: a row per frame, a footprint polygon per keyframe blended, the camera, stats.
  std::ifstream frames_csv(session + "/frames.csv");
  std::string line;
  ASSERT_TRUE(std::getline(frames_csv, line));
  EXPECT_EQ(line, "index,t_v_s,state,map_id");
  int64_t rows = 0;
  while (std::getline(frames_csv, line)) ++rows;
  EXPECT_EQ(rows, r.frames);
  const nlohmann::json footprints = nlohmann::json::parse(std::ifstream(session + "/footprints.geojson"));
  EXPECT_EQ(footprints.at("type"), "FeatureCollection");
  ASSERT_EQ(static_cast<int64_t>(footprints.at("features").size()), r.keyframes_in_mosaic);
  const auto& f0 = footprints.at("features").at(0);
  EXPECT_EQ(f0.at("geometry").at("type"), "Polygon");
  const auto& ring = f0.at("geometry").at("coordinates").at(0);
  EXPECT_EQ(ring.front(), ring.back());  // closed
  const Geodetic origin = world.enu().origin();
  EXPECT_NEAR(ring.front().at(0).get<double>(), origin.lon_deg, 0.01);  // lon, lat order
  EXPECT_NEAR(ring.front().at(1).get<double>(), origin.lat_deg, 0.01);
  for (const char* key : {"id", "t_v_s", "order", "map_id"}) EXPECT_TRUE(f0.at("properties").contains(key)) << key;
  const Camera camera = LoadCameraYaml(session + "/camera.yaml");
  EXPECT_EQ(camera.width(), world.camera().width());
  const nlohmann::json stats = nlohmann::json::parse(std::ifstream(session + "/stats.json"));
  EXPECT_EQ(stats.at("frames").get<int64_t>(), r.frames);
  EXPECT_EQ(stats.at("keyframes_in_mosaic").get<int64_t>(), r.keyframes_in_mosaic);
  EXPECT_EQ(stats.at("tiles").get<int64_t>(), r.tiles);
  EXPECT_TRUE(stats.at("georeferenced").get<bool>());
  EXPECT_NEAR(stats.at("t_vg_s").get<double>(), r.georeference.t_vg_s, 1e-9);
  EXPECT_TRUE(stats.at("timings_s").contains("final pass"));
}

TEST(MappingPipeline, WithoutAnyFixItSaysSoAndWritesNoMosaic) {
  SimScenario scenario = LoadScenario("", {"flight.duration_s=8", "flight.fps=5", "world.margin_m=40"});
  const SimulatedWorld world(scenario);
  const std::string session = testing::MakeTempDir("pipeline_nofix");
  PipelineSetup setup;
  setup.camera = world.camera();
  setup.out_dir = session;
  setup.deterministic = true;
  const AppConfig config = DefaultAppConfig();
  MappingPipeline pipeline(config, setup);
  for (size_t i = 0; i < world.frames().size(); ++i) ASSERT_TRUE(pipeline.PushFrame(world.FrameAt(i)));
  const PipelineResult r = pipeline.Finish();
  EXPECT_FALSE(r.georeferenced);
  EXPECT_EQ(r.no_georeference_reason, "no GPS fix was given");
  EXPECT_FALSE(fs::exists(session + "/mosaic.vrt"));
  // The record still says what happened.
  const nlohmann::json stats = nlohmann::json::parse(std::ifstream(session + "/stats.json"));
  EXPECT_FALSE(stats.at("georeferenced").get<bool>());
  EXPECT_EQ(stats.at("no_georeference_reason"), "no GPS fix was given");
  EXPECT_EQ(stats.at("frames").get<int64_t>(), r.frames);
}

TEST(MappingPipeline, RejectsOptionsOutOfRangeByName) {
  AppConfig config = DefaultAppConfig();
  config.pipeline.settle_keyframes = -1;
  PipelineSetup setup;
  setup.camera = Camera::Pinhole(640, 480, 500, 500, 319.5, 239.5);
  try {
    MappingPipeline pipeline(config, setup);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("settle_keyframes"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace orthofuse
