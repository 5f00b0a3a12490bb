// ViewEventForwarder: the pipeline's events fed into a live MapScene. Synthetic events for the
// projection and the corner cases; then the events of a real (simulated, tiny) pipeline run,
// whose scene must show what `orthofuse view` reads back from the session's own files.
#include "app/view_events.h"

#include <gtest/gtest.h>

#include <algorithm>

#include <cmath>
#include <mutex>
#include <set>

#include "app/pipeline/mapping_pipeline.h"
#include "app/sim/sim_world.h"
#include "render/session_data.h"
#include "render/test_session.h"

namespace orthofuse {
namespace {

MosaicStartedEvent Started(double lat, double lon, int level, int epsg) {
  MosaicStartedEvent e;
  e.origin_lat_deg = lat, e.origin_lon_deg = lon, e.origin_alt_m = 400;
  e.level = level, e.gsd_m = 0.05 * (1 << level), e.epsg = epsg;
  return e;
}

FootprintEvent Footprint(int64_t id, int64_t order, Eigen::Vector2d centre_enu, double half_m) {
  FootprintEvent f;
  f.keyframe_id = id;
  f.order = order;
  f.t_v_ns = SecondsToNs(0.5 * order);
  f.enu_from_cam.translation = Eigen::Vector3d(centre_enu.x(), centre_enu.y(), 80.0);
  for (const auto& d : {Eigen::Vector2d(-1, -1), Eigen::Vector2d(1, -1), Eigen::Vector2d(1, 1), Eigen::Vector2d(-1, 1)}) {
    f.corners_in_enu.push_back(centre_enu + half_m * d);
  }
  return f;
}

// On the zone's central meridian (9° E, EPSG:32632) the grid is true north and the scale
// 0.9996: an ENU square of 16 m lands as a 15.994 m square around the origin's UTM point.
TEST(ViewEventForwarder, ProjectsFootprintsIntoTheMapAndWaitsForTheOrigin) {
  const std::string dir = testing::MakeTempDir("view_events");
  MapScene scene(dir, 1, 32632);
  ViewEventForwarder forward(&scene);
  forward(Footprint(7, 0, {0, 0}, 8));  // before the mosaic's origin: kept, not lost
  scene.Drain();
  EXPECT_TRUE(scene.content().footprints.empty());
  forward(Started(46.5, 9.0, 1, 32632));
  forward(Footprint(8, 1, {20, 0}, 8));
  ASSERT_TRUE(scene.Drain());
  const UtmProjection utm = UtmProjection::FromEpsg(32632);
  const Eigen::Vector2d origin = utm.Forward(46.5, 9.0);
  ASSERT_EQ(scene.content().footprints.size(), 2u);
  const SessionFootprint& a = scene.content().footprints[0];
  EXPECT_EQ(a.id, 7);
  ASSERT_EQ(a.ring_m.size(), 4u);
  EXPECT_NEAR(a.ring_m[0].x() - origin.x(), -8 * 0.9996, 0.01);
  EXPECT_NEAR(a.ring_m[0].y() - origin.y(), -8 * 0.9996, 0.01);
  EXPECT_NEAR((a.ring_m[2] - a.ring_m[0]).norm(), 16 * 0.9996 * std::sqrt(2.0), 0.01);
  const SessionFootprint& b = scene.content().footprints[1];
  EXPECT_EQ(b.order, 1);
  EXPECT_DOUBLE_EQ(b.t_v_s, 0.5);
  ASSERT_EQ(scene.content().track.size(), 2u);
  EXPECT_NEAR(scene.content().track[1].xy_m.x() - origin.x(), 20 * 0.9996, 0.01);
  EXPECT_NEAR(scene.content().track[1].alt_m, 480, 0.01);

  // Re-blended (the same keyframe at a corrected pose): moved, not doubled.
  forward(Footprint(7, 2, {0, 10}, 8));
  scene.Drain();
  ASSERT_EQ(scene.content().footprints.size(), 2u);
  EXPECT_EQ(scene.content().footprints.back().id, 7);
  EXPECT_EQ(scene.content().track.size(), 2u);
  EXPECT_NEAR(scene.content().track[0].xy_m.y() - origin.y(), 10 * 0.9996, 0.01);
  EXPECT_EQ(forward.footprints_dropped(), 0);
}

TEST(ViewEventForwarder, ProgressGeoreferenceAndTrackingMakeTheStatusLine) {
  MapScene scene(testing::MakeTempDir("view_events_status"), 1, 32632);
  ViewEventForwarder forward(&scene);
  ProgressEvent p;
  p.frames = 120, p.keyframes = 30, p.blended = 25, p.frames_per_s = 9.5;
  forward(p);
  TrackingEvent t;
  t.state = "lost";
  forward(t);
  GeoreferenceEvent g;
  g.version = 3, g.t_vg_s = -1.3, g.t_vg_sigma_s = 0.02, g.observable = true;
  forward(g);
  ASSERT_TRUE(scene.Drain());
  EXPECT_EQ(StatusText(scene.content().status),
            "frames 120 | lost | keyframes 25 | 9.5 fps | t_vg -1.3000 +/- 0.0200 s | georef published v3");
  g.observable = false;
  forward(g);
  scene.Drain();
  EXPECT_TRUE(std::isnan(scene.content().status.t_vg_sigma_s));
}

TEST(ViewEventForwarder, AnUnknownEpsgDropsFootprintsAndSaysSo) {
  MapScene scene(testing::MakeTempDir("view_events_epsg"), 1, 32632);
  ViewEventForwarder forward(&scene);
  forward(Started(46.5, 9.0, 1, 4326));  // not a projected CRS the renderer draws in
  forward(Footprint(1, 0, {0, 0}, 8));
  scene.Drain();
  EXPECT_TRUE(scene.content().footprints.empty());
  EXPECT_EQ(forward.footprints_dropped(), 1);
}

// Records every event of a run, to replay into a scene made for the mosaic it started.
struct Recorder {
  std::mutex mutex;
  std::vector<PipelineEvent> events;
  void operator()(const PipelineEvent& e) {
    std::lock_guard<std::mutex> lock(mutex);
    events.push_back(e);
  }
};

// A tiny simulated flight (20 s at 5 frames/s: two 40 m lanes and the turn) through the real
// MappingPipeline: the live scene ends up with the
// tiles and footprints `orthofuse view` reads from the session folder afterwards.
TEST(ViewEventForwarder, ARealRunsEventsGiveTheSceneTheSessionFilesDescribe) {
  const SimulatedWorld world(LoadScenario("", {"flight.duration_s=20", "flight.lane_length_m=40", "flight.fps=5",
                                               "world.margin_m=30", "gps.t_vg_s=-1.3"}));
  const std::string session = testing::MakeTempDir("view_events_run");
  PipelineSetup setup;
  setup.camera = world.camera();
  setup.out_dir = session;
  setup.deterministic = true;
  setup.total_frames = static_cast<int64_t>(world.frames().size());
  const AppConfig config = DefaultAppConfig();  // the pipeline keeps a reference
  MappingPipeline pipeline(config, setup);
  Recorder recorder;
  pipeline.AddListener([&](const PipelineEvent& e) { recorder(e); });
  // Fixes interleaved with the frames as a live stream gives them (t_g = t_v + t_vg).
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

  const MosaicStartedEvent* started = nullptr;
  for (const PipelineEvent& e : recorder.events) {
    if ((started = std::get_if<MosaicStartedEvent>(&e)) != nullptr) break;
  }
  ASSERT_NE(started, nullptr);
  MapScene live(session, started->level, started->epsg);
  ViewEventForwarder forward(&live);
  std::set<TileId> tiles;
  for (const PipelineEvent& e : recorder.events) {
    forward(e);
    if (const auto* t = std::get_if<TileEvent>(&e)) tiles.insert(t->tile);
  }
  live.Drain();

  const SessionData files = LoadSession(session, false);
  EXPECT_EQ(files.epsg, started->epsg);
  EXPECT_EQ(files.level, started->level);
  // Every tile of the session, and only those, fed live; drawn as the file holds it.
  EXPECT_EQ(std::vector<TileId>(tiles.begin(), tiles.end()), files.tiles);
  for (const TileId& t : files.tiles) {
    ASSERT_TRUE(live.source().Exists(t)) << t.ToString();
  }
  MapScene from_files(files);
  const TileId some = files.tiles[files.tiles.size() / 2];
  EXPECT_EQ(cv::norm(live.source().Get(some), from_files.source().Get(some), cv::NORM_INF), 0.0);
  // The footprints: one per keyframe blended, the same polygons as footprints.geojson (which
  // holds each keyframe's last blend; WGS84 rounded to 1e-9°).
  ASSERT_EQ(live.content().footprints.size(), files.footprints.size());
  EXPECT_EQ(static_cast<int64_t>(files.footprints.size()), r.keyframes_in_mosaic);
  for (const SessionFootprint& f : files.footprints) {
    const SessionFootprint* g = nullptr;
    for (const SessionFootprint& h : live.content().footprints) {
      if (h.id == f.id) g = &h;
    }
    ASSERT_NE(g, nullptr) << f.id;
    ASSERT_EQ(g->ring_m.size(), f.ring_m.size());
    EXPECT_EQ(g->order, f.order);
    // The same polygon; footprints.geojson orients rings counter-clockwise (RFC 7946), so the
    // vertex order may differ from the event's: every vertex has its twin within 1 cm.
    for (const auto& v : f.ring_m) {
      double nearest = 1e18;
      for (const auto& w : g->ring_m) nearest = std::min(nearest, (v - w).norm());
      EXPECT_NEAR(nearest, 0, 0.01);
    }
  }
  // The status line: the final progress and the last georeference.
  EXPECT_EQ(live.content().status.frames, r.frames);
  EXPECT_EQ(live.content().status.keyframes, r.keyframes_in_mosaic);
  EXPECT_NEAR(live.content().status.t_vg_s, r.georeference.t_vg_s, 1e-9);
  EXPECT_EQ(forward.footprints_dropped(), 0);
}

}  // namespace
}  // namespace orthofuse
