// orthofuse: real-time UAV orthomosaic mapping. The command line: one subcommand per job.
#include <CLI/CLI.hpp>
#include <glog/logging.h>

#include <exception>
#include <filesystem>
#include <iostream>
#include <limits>
#include <new>
#include <system_error>

#include "app/commands.h"
#include "app/eval/eval_command.h"
#include "app/gps_synth_command.h"
#include "app/listen_command.h"
#include "app/live_command.h"
#include "app/merge_command.h"
#include "app/pipeline/known_poses.h"
#include "app/render_command.h"
#include "app/report_command.h"
#include "app/run_command.h"
#include "app/sim/simulate.h"
#include "app/slam_command.h"
#include "app/stream_command.h"
#include "core/base/exit_codes.h"
#include "core/base/input_error.h"
#include "core/base/io_error.h"

namespace {

constexpr const char* kVersion = "orthofuse 0.1.0";

// Bad input exits 2 with one line naming the file/line/key; an I/O or resource failure 3;
// anything else 1 (core/base/exit_codes.h).
int Guarded(const std::function<int()>& job) {
  try {
    return job();
  } catch (const orthofuse::InputError& e) {
    std::cerr << "orthofuse: error: " << e.what() << "\n";
    return orthofuse::kExitBadInput;
  } catch (const orthofuse::IoError& e) {
    std::cerr << "orthofuse: I/O failure: " << e.what() << "\n";
    return orthofuse::kExitIoError;
  } catch (const std::bad_alloc& e) {
    std::cerr << "orthofuse: out of memory: " << e.what() << "\n";
    return orthofuse::kExitIoError;
  } catch (const std::system_error& e) {  // std::ios_base::failure too
    std::cerr << "orthofuse: I/O failure: " << e.what() << "\n";
    return orthofuse::kExitIoError;
  } catch (const std::exception& e) {
    std::cerr << "orthofuse: failed: " << e.what() << "\n";
    return orthofuse::kExitInternalError;
  }
}

}  // namespace

int main(int argc, char** argv) {
  google::InitGoogleLogging(argv[0]);
  FLAGS_logtostderr = true;

  CLI::App app{"orthofuse: real-time UAV orthomosaic mapping from video or photos and GPS"};
  app.set_version_flag("--version", kVersion);
  app.require_subcommand(1);
  std::string config_file;
  int verbosity = 0;
  app.add_option("--config", config_file, "YAML configuration (default: built-in defaults, "
                                          "documented in config/default.yaml)")
      ->check(CLI::ExistingFile);
  app.add_option("-v,--verbose", verbosity, "log verbosity (0: milestones; 1-2: per frame)")
      ->check(CLI::Range(0, 3));

  orthofuse::InfoArgs info;
  CLI::App* info_cmd = app.add_subcommand(
      "info", "print what a flight folder, video, photo folder, NPU dataset or GPS log holds");
  info_cmd->add_option("path", info.path, "file or folder")->required();
  info_cmd->add_option("--camera", info.camera, "camera profile name or YAML file to use");
  info_cmd->add_option("--max-issues", info.max_issues, "skipped-record messages per file")
      ->check(CLI::NonNegativeNumber);
  info_cmd->add_flag("--system", info.system, "also list libraries, GDAL drivers, GL back ends");

  orthofuse::ConfigArgs config_args;
  CLI::App* config_cmd = app.add_subcommand(
      "config", "check a configuration file and print the values in effect");
  config_cmd->add_option("file", config_args.file, "YAML file (default: built-in defaults)");

  orthofuse::SimulateArgs sim;
  CLI::App* sim_cmd = app.add_subcommand(
      "simulate", "write a simulated flight (frames, GPS logs, camera) with its ground truth");
  sim_cmd->add_option("--out", sim.out_dir, "output flight folder")->required();
  sim_cmd->add_option("--scenario", sim.scenario_file, "YAML scenario (default: built-in)")
      ->check(CLI::ExistingFile);
  sim_cmd->add_option("--set", sim.sets, "override a scenario key, e.g. flight.altitude_m=120")
      ->take_all();
  sim_cmd->add_flag("--force", sim.force, "write into a folder that is not empty");
  bool sim_reverse = false;
  sim_cmd->add_flag("--reverse", sim_reverse, "reversed playback: the frames in reverse order on a "
                                              "forward clock (same as --set flight.reverse=true)");

  orthofuse::EvalArgs eval;
  CLI::App* eval_cmd = app.add_subcommand(
      "eval", "score a result (mosaic, keyframes.csv, sync.json) against a simulated flight's truth");
  eval_cmd->add_option("--truth", eval.truth_dir, "the simulated flight folder (or its truth/)")
      ->required()->check(CLI::ExistingDirectory);
  eval_cmd->add_option("--result", eval.result_dir, "the session folder to score")
      ->required()->check(CLI::ExistingDirectory);
  eval_cmd->add_option("--mosaic", eval.mosaic, "mosaic raster (default: mosaic.tif, else mosaic.vrt)");
  eval_cmd->add_option("--out", eval.out_dir, "where eval.json and the plots go (default: --result)");

  orthofuse::EvalSuiteArgs suite;
  CLI::App* suite_cmd = app.add_subcommand(
      "eval-suite", "summarise many eval.json files: suite.md table and cumulative error plots");
  suite_cmd->add_option("inputs", suite.inputs, "folders (searched for eval.json) or eval.json files")
      ->required();
  suite_cmd->add_option("--out", suite.out_dir, "where suite.md, suite.csv and the plots go "
                                                "(default: the first folder)");

  orthofuse::MapArgs map_args;
  CLI::App* map_cmd = app.add_subcommand(
      "map", "blend a dataset with known poses (NPU dataset, simulated flight) into GeoTIFF tiles");
  map_cmd->add_option("input", map_args.input, "NPU dataset or simulated flight folder")->required();
  map_cmd->add_option("--out", map_args.out_dir, "session folder")->required();
  map_cmd->add_option("--gsd", map_args.gsd_m, "mosaic metres per pixel (default: from the poses)")
      ->check(CLI::PositiveNumber);
  map_cmd->add_option("--dem", map_args.dem_path,
                      "ground model from a DEM GeoTIFF (ellipsoidal heights, e.g. FLIGHT/truth/dem.tif; "
                      "default: the plane)")
      ->check(CLI::ExistingFile);
  int map_bands = 0, map_memory_mb = 0;
  map_cmd->add_option("--bands", map_bands, "multiband pyramid bands (overrides blender.num_bands)")
      ->check(CLI::Range(1, 8));
  map_cmd->add_option("--memory-mb", map_memory_mb,
                      "memory for tile pyramids + keyframe cache, MiB; the rest spills to SESSION/spill "
                      "(overrides blender.memory_budget_mb)")
      ->check(CLI::Range(1, 1 << 20));
  map_cmd->add_flag("--force", map_args.force, "write into a folder that is not empty");
  std::string map_camera;
  map_cmd->add_option("--camera", map_camera, "camera profile name or YAML file (default: the input's own)");
  int64_t map_stride = 0;
  map_cmd->add_option("--stride", map_stride, "use every n-th frame as a keyframe (overrides frames.stride)")
      ->check(CLI::PositiveNumber);
  map_cmd->add_flag("--check-alignment", map_args.check_alignment,
                    "measure how well neighbouring keyframes line up (slower)");
  bool no_gain = false;
  map_cmd->add_flag("--no-gain-compensation", no_gain, "blend keyframes with their own exposure");

  orthofuse::ReplayRequest run_args;
  CLI::App* run_cmd = app.add_subcommand(
      "run", "map a flight end to end from video and GPS: SLAM, time sync, georeference, mosaic");
  run_cmd->add_option("input", run_args.input, "flight folder, photo folder, video or NPU dataset")->required();
  run_cmd->add_option("--out", run_args.out_dir, "session folder")->required();
  run_cmd->add_option("--gps", run_args.gps, "GPS log to use (default: the input's own)");
  run_cmd->add_option("--gsd", run_args.gsd_m, "mosaic metres per pixel (default: from the keyframes)")
      ->check(CLI::PositiveNumber);
  run_cmd->add_option("--camera", run_args.camera, "camera profile name or YAML file (default: the input's own)");
  run_cmd->add_option("--max-frames", run_args.max_frames, "stop after this many frames (>= 1; default: all)")
      ->check(CLI::Range(int64_t{1}, std::numeric_limits<int64_t>::max()));
  run_cmd->add_flag("--deterministic", run_args.deterministic,
                    "local mapping inline: the same input gives the same keyframes (slower)");
  run_cmd->add_flag("--force", run_args.force, "write into a folder that is not empty");
  int run_stride = 0;
  run_cmd->add_option("--stride", run_stride, "track every n-th frame (overrides frames.stride)")
      ->check(CLI::PositiveNumber);
  double t_vg_hint = 0.0, t_vg_window = 0.0;
  CLI::Option* t_vg_hint_opt = run_cmd->add_option(
      "--t-vg-hint", t_vg_hint,
      "GPS-video clock offset t_g - t_v you know, seconds: search only around it (sync.t_vg_hint_s)");
  CLI::Option* t_vg_window_opt =
      run_cmd->add_option("--t-vg-window", t_vg_window, "half-width of the search around --t-vg-hint, seconds "
                                                        "(sync.t_vg_window_s, default 10)")
          ->check(CLI::PositiveNumber)
          ->needs(t_vg_hint_opt);

  orthofuse::SlamArgs slam_args;
  CLI::App* slam_cmd = app.add_subcommand(
      "slam", "run the feature SLAM alone and score it against the input's reference trajectory");
  slam_cmd->add_option("input", slam_args.input, "flight folder, frame folder or NPU dataset")->required();
  slam_cmd->add_option("--out", slam_args.out_dir, "where the trajectories and slam_eval.json go")->required();
  slam_cmd->add_flag("--reverse", slam_args.reverse, "play the frames backwards (frame lists only)");
  slam_cmd->add_flag("--deterministic", slam_args.deterministic, "local mapping inline (reproducible)");
  std::string slam_camera;
  slam_cmd->add_option("--camera", slam_camera, "camera profile name or YAML file (default: the input's own)");

  orthofuse::GpsSynthArgs synth_args;
  CLI::App* synth_cmd = app.add_subcommand(
      "gps-from-poses", "write a GPS log synthesised from an NPU dataset's reference trajectory");
  synth_cmd->add_option("input", synth_args.input, "NPU dataset folder")->required();
  synth_cmd->add_option("--out", synth_args.out_csv, "CSV file to write")->required();
  synth_cmd->add_option("--t-vg", synth_args.t_vg_s, "clock offset t_g - t_v, seconds");
  synth_cmd->add_option("--rate", synth_args.rate_hz, "fixes per second");
  synth_cmd->add_option("--hacc", synth_args.hacc_m, "horizontal noise, 1-sigma per axis, metres");
  synth_cmd->add_option("--vacc", synth_args.vacc_m, "vertical noise, 1-sigma, metres");
  synth_cmd->add_option("--seed", synth_args.seed, "noise seed");

  orthofuse::ExportArgs export_args;
  CLI::App* export_cmd = app.add_subcommand(
      "export", "write a session's mosaic as one Cloud-Optimized GeoTIFF (and XYZ web tiles)");
  export_cmd->add_option("session", export_args.session_dir, "session folder (with mosaic.vrt)")
      ->required()->check(CLI::ExistingDirectory);
  export_cmd->add_option("--cog", export_args.cog_path, "output COG (default: SESSION/mosaic.tif)");
  export_cmd->add_option("--xyz-min-zoom", export_args.xyz_min_zoom, "also write web tiles from this zoom")
      ->check(CLI::Range(0, 24));
  export_cmd->add_option("--xyz-max-zoom", export_args.xyz_max_zoom, "... to this zoom")->check(CLI::Range(0, 24));
  export_cmd->add_option("--xyz-format", export_args.xyz_format, "PNG or WEBP")
      ->check(CLI::IsMember({"PNG", "WEBP"}));

  orthofuse::RenderArgs render_args;
  CLI::App* render_cmd = app.add_subcommand(
      "render", "draw a session off screen (OSMesa, no display): a PNG of any box, a time-lapse MP4");
  render_cmd->add_option("session", render_args.session_dir, "session folder")->required()->check(CLI::ExistingDirectory);
  render_cmd->add_option("--out", render_args.out, "PNG to write");
  render_cmd->add_option("--size", render_args.size, "WxH pixels (default: the box at the mosaic's GSD, <= 4096)");
  render_cmd->add_option("--bbox", render_args.bbox, "x_min,y_min,x_max,y_max in the map CRS, metres");
  render_cmd->add_option("--bbox-wgs84", render_args.bbox_wgs84, "lon_min,lat_min,lon_max,lat_max, degrees");
  render_cmd->add_option("--overlays", render_args.overlays,
                         "all, none, or track,gps,footprints,grid,scale,north,status");
  render_cmd->add_option("--background", render_args.background, "B,G,R,A of the uncovered ground (A < 255: transparent)");
  render_cmd->add_option("--timelapse", render_args.timelapse, "MP4 of the mosaic growing over the flight");
  render_cmd->add_option("--timelapse-size", render_args.timelapse_size, "WxH of the time-lapse");
  render_cmd->add_option("--every", render_args.keyframes_per_frame, "one time-lapse frame per N keyframes (default: from --duration)")
      ->check(CLI::NonNegativeNumber);
  render_cmd->add_option("--duration", render_args.duration_s, "seconds of growing mosaic in the time-lapse")
      ->check(CLI::PositiveNumber);
  render_cmd->add_option("--fps", render_args.fps, "time-lapse frames per second")->check(CLI::PositiveNumber);

  orthofuse::ViewArgs view_args;
  CLI::App* view_cmd = app.add_subcommand(
      "view", "open a session in a window (drag pans, wheel zooms, F follows, R fits, S screenshot, Q quits)");
  view_cmd->add_option("session", view_args.session_dir, "session folder")->required()->check(CLI::ExistingDirectory);
  view_cmd->add_option("--size", view_args.size, "window WxH");
  view_cmd->add_option("--overlays", view_args.overlays, "all, none, or track,gps,footprints,grid,scale,north,status");
  view_cmd->add_option("--screenshot", view_args.screenshot, "save the window to this PNG after --frames frames and exit");
  view_cmd->add_option("--frames", view_args.frames, "once every tile is drawn, frames to draw before the screenshot and exit (default 30)")
      ->check(CLI::NonNegativeNumber);
  view_cmd->add_flag("--follow", view_args.follow, "start following the drone");
  view_cmd->add_option("--lod-bias", view_args.lod_bias, "tile level offset (< 0: finer tiles, more of them)")
      ->check(CLI::Range(-8, 8));
  orthofuse::MergeArgs merge_args;
  CLI::App* merge_cmd = app.add_subcommand(
      "merge", "merge many sessions into one regional mosaic on the same tile grid (co-registered, "
               "gain-matched; idempotent steps: --plan-only, --tiles K/N, --finish)");
  merge_cmd->add_option("sessions", merge_args.sessions, "session folders (may be omitted once REGION/region.json names them)");
  merge_cmd->add_option("--out", merge_args.out_dir, "region folder")->required();
  merge_cmd->add_option("--tiles", merge_args.tiles, "merge only the K-th of N tile ranges, 0 <= K < N (no finish)");
  merge_cmd->add_flag("--finish", merge_args.finish, "only the finish step: mosaic.vrt and mosaic.tif (COG, overviews)");
  merge_cmd->add_flag("--plan-only", merge_args.plan_only, "only co-register and gain-match (REGION/region.json)");
  merge_cmd->add_option("--reference", merge_args.reference, "session (folder or name) that keeps its georeference");
  merge_cmd->add_flag("--no-coregister", merge_args.no_coregister, "keep every session's GPS georeference");
  merge_cmd->add_flag("--no-gain", merge_args.no_gain, "no exposure gain between flights");
  merge_cmd->add_flag("--reregister", merge_args.reregister, "recompute every session's correction and gain");
  merge_cmd->add_flag("--agreement", merge_args.agreement,
                      "measure the flights' disagreement in their overlap before/after co-registration");
  merge_cmd->add_flag("--no-session-weights", merge_args.no_session_weights,
                      "blend by distance from the coverage edge even where sessions wrote weights/");
  merge_cmd->add_option("--gcp", merge_args.gcp,
                        "ground control points (OpenDroneMap gcp_list.txt; image_name: a georeferenced session "
                        "mosaic in which the point was picked) pinning the whole region")
      ->check(CLI::ExistingFile);
  merge_cmd->add_option("--bands", merge_args.bands, "multiband bands across flights (default blender.num_bands)")
      ->check(CLI::Range(1, 7));
  merge_cmd->add_option("--memory-mb", merge_args.memory_mb, "memory budget, MiB (tile cache = half)")
      ->check(CLI::Range(16, 1 << 20));
  orthofuse::ReportArgs report_args;
  CLI::App* report_cmd = app.add_subcommand(
      "report", "write a session's report.html, map viewer (index.html) and stats.json figures");
  report_cmd->add_option("session", report_args.session_dir, "session folder")->required()->check(CLI::ExistingDirectory);
  orthofuse::ServeArgs serve_args;
  CLI::App* serve_cmd = app.add_subcommand(
      "serve", "serve a session (or a folder of sessions) over HTTP: the map viewer, live tiles");
  serve_cmd->add_option("root", serve_args.root, "session folder or folder of sessions")->required()->check(CLI::ExistingDirectory);
  serve_cmd->add_option("--port", serve_args.port, "TCP port (0: any free port)")->check(CLI::Range(0, 65535));
  serve_cmd->add_option("--bind", serve_args.bind, "address to listen on (default: loopback only)");
  serve_cmd->add_option("--seconds", serve_args.seconds, "stop after this long (default: until Ctrl-C)")
      ->check(CLI::NonNegativeNumber);
  orthofuse::StreamArgs stream_args;
  stream_args.options.video_url = "udp://127.0.0.1:5600";
  stream_args.options.telemetry_url = "udp://127.0.0.1:14551";
  double stream_t_vg = 0.0;
  std::vector<std::string> stream_video_outages, stream_telemetry_outages;
  CLI::Option* stream_t_vg_opt = nullptr;
  CLI::App* stream_cmd = app.add_subcommand(
      "stream", "play a flight folder as a live drone: H.264 MPEG-TS video and NMEA/MAVLink telemetry");
  {
    orthofuse::FlightStreamOptions& so = stream_args.options;
    stream_cmd->add_option("flight", so.flight, "flight folder (simulate's output), frame folder, NPU dataset or video")
        ->required();
    stream_cmd->add_option("--video", so.video_url, "video destination, e.g. udp://127.0.0.1:5600 (\"\": none)")
        ->capture_default_str();
    stream_cmd->add_option("--telemetry", so.telemetry_url, "telemetry destination, udp://IPv4:PORT (\"\": none)")
        ->capture_default_str();
    stream_cmd->add_option("--format", so.format, "telemetry format")->check(CLI::IsMember({"nmea", "mavlink"}))
        ->capture_default_str();
    stream_cmd->add_option("--mavlink-version", so.mavlink_version, "MAVLink 1 or 2")->check(CLI::IsMember({1, 2}));
    stream_cmd->add_option("--speed", so.speed, "playback speed")->check(CLI::Range(0.1, 10.0))->capture_default_str();
    stream_cmd->add_option("--gps", so.gps, "GPS log to send (default: the flight's log with the most fixes)");
    stream_t_vg_opt = stream_cmd->add_option("--t-vg", stream_t_vg,
                                             "true clock offset t_g - t_v, seconds (default: truth/scenario.yaml)");
    stream_cmd->add_flag("--keep-gps-time", so.keep_gps_time, "send the log's own fix times, not re-based to now");
    stream_cmd->add_option("--max-frames", so.max_frames, "stop after this many frames")->check(CLI::NonNegativeNumber);
    stream_cmd->add_option("--bitrate", so.bitrate_kbps, "video bitrate, kbit/s (default: constant quality)")
        ->check(CLI::NonNegativeNumber);
    stream_cmd->add_option("--video-outage", stream_video_outages,
                           "START:DURATION, seconds after the first frame: send no video meanwhile (repeatable)");
    stream_cmd->add_option("--telemetry-outage", stream_telemetry_outages,
                           "START:DURATION: send no telemetry meanwhile (repeatable)");
  }
  orthofuse::LiveRequest live_args;
  CLI::App* live_cmd = app.add_subcommand(
      "live", "map a flight while it flies, from a live video stream and a telemetry stream (Ctrl-C finishes)");
  live_cmd->add_option("--video", live_args.video_url, "video source: udp://0.0.0.0:5600, rtsp://..., /dev/video0, a file")
      ->required();
  live_cmd->add_option("--telemetry", live_args.telemetry_url,
                       "telemetry source: udp://0.0.0.0:14551, tcp://HOST:PORT, serial:///dev/ttyUSB0?baud=57600, gpsd://")
      ->required();
  live_cmd->add_option("--format", live_args.format, "telemetry format")
      ->check(CLI::IsMember({"auto", "nmea", "mavlink"}))->capture_default_str();
  live_cmd->add_option("--out", live_args.out_dir, "session folder")->required();
  live_cmd->add_option("--camera", live_args.camera, "camera profile name or YAML file (default: camera.profile)");
  live_cmd->add_option("--gsd", live_args.gsd_m, "mosaic metres per pixel (default: from the keyframes)")
      ->check(CLI::NonNegativeNumber);
  live_cmd->add_option("--seconds", live_args.max_seconds, "stop after this long (default: Ctrl-C)")
      ->check(CLI::NonNegativeNumber);
  live_cmd->add_option("--idle-stop", live_args.idle_stop_s,
                       "stop once the video has been silent this many seconds after its first frame (default: never)")
      ->check(CLI::NonNegativeNumber);
  live_cmd->add_flag("--realtime", live_args.realtime, "a video file: play it at its own frame rate");
  live_cmd->add_flag("--pts-clock", live_args.pts_clock, "frame times from the stream's PTS anchored to arrival");
  live_cmd->add_flag("--force", live_args.force, "write into a folder that is not empty");
  orthofuse::ListenArgs listen_args;
  CLI::App* listen_cmd = app.add_subcommand(
      "listen", "check live inputs: print what a video stream and a telemetry stream deliver");
  listen_cmd->add_option("--video", listen_args.video_url, "video source, e.g. udp://0.0.0.0:5600, rtsp://..., /dev/video0");
  listen_cmd->add_option("--telemetry", listen_args.telemetry_url,
                         "telemetry source: udp://0.0.0.0:14551, tcp://HOST:PORT, serial:///dev/ttyUSB0?baud=57600, gpsd://");
  listen_cmd->add_option("--format", listen_args.format, "telemetry format")
      ->check(CLI::IsMember({"auto", "nmea", "mavlink"}))->capture_default_str();
  listen_cmd->add_option("--seconds", listen_args.seconds, "stop after this long (default: Ctrl-C)")
      ->check(CLI::NonNegativeNumber);
  listen_cmd->add_option("--snapshot", listen_args.snapshot, "write the last frame received to this image file");
  listen_cmd->add_flag("--realtime", listen_args.realtime, "a video file: play it at its own frame rate");

  // Every usage error (an unknown option, a value out of range, a missing --config file)
  // exits with the documented "bad input" code, not CLI11's own numbers.
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? orthofuse::kExitOk : orthofuse::kExitBadInput;
  }
  FLAGS_v = verbosity;
  FLAGS_minloglevel = verbosity > 0 ? google::GLOG_INFO : google::GLOG_WARNING;

  return Guarded([&] {
    if (*config_cmd) return orthofuse::RunConfig(config_args);
    if (*report_cmd) return orthofuse::RunReport(report_args);
    if (*serve_cmd) return orthofuse::RunServe(serve_args);
    orthofuse::AppConfig config = config_file.empty() ? orthofuse::DefaultAppConfig()
                                                      : orthofuse::LoadAppConfig(config_file);
    if (map_stride > 0) config.frames.stride = map_stride;
    if (run_stride > 0) config.frames.stride = run_stride;
    if (t_vg_hint_opt->count() > 0) config.sync.t_vg_hint_s = t_vg_hint;
    if (t_vg_window_opt->count() > 0) config.sync.t_vg_window_s = t_vg_window;
    if (map_bands > 0) config.blender.num_bands = map_bands;
    if (map_memory_mb > 0) config.blender.memory_budget_mb = map_memory_mb;
    if (no_gain) config.blender.gain.enabled = false;
    if (*map_cmd && !map_camera.empty()) config.camera.profile = map_camera;
    if (*slam_cmd && !slam_camera.empty()) config.camera.profile = slam_camera;
    if (*info_cmd) return orthofuse::RunInfo(info, config);
    if (sim_reverse) sim.sets.push_back("flight.reverse=true");
    if (*sim_cmd) return orthofuse::RunSimulate(sim);
    if (*eval_cmd) return orthofuse::RunEval(eval);
    if (*suite_cmd) return orthofuse::RunEvalSuite(suite);
    if (*map_cmd) return orthofuse::RunMap(map_args, config);
    if (*run_cmd) return orthofuse::RunRun(run_args, config);
    if (*slam_cmd) return orthofuse::RunSlam(slam_args, config);
    if (*synth_cmd) return orthofuse::RunGpsSynth(synth_args);
    if (*render_cmd) return orthofuse::RunRender(render_args);
    if (*view_cmd) return orthofuse::RunView(view_args);
    if (*merge_cmd) return orthofuse::RunMerge(merge_args, config);
    if (*listen_cmd) return orthofuse::RunListen(listen_args);
    if (*live_cmd) return orthofuse::RunLive(live_args, config);
    if (*stream_cmd) {
      if (stream_t_vg_opt->count() > 0) stream_args.options.t_vg_s = stream_t_vg;
      stream_args.options.video_outages = orthofuse::ParseOutages("--video-outage", stream_video_outages);
      stream_args.options.telemetry_outages = orthofuse::ParseOutages("--telemetry-outage", stream_telemetry_outages);
      return orthofuse::RunStream(stream_args, config);
    }
    if (*export_cmd) {
      if (export_args.xyz_min_zoom >= 0 && export_args.xyz_max_zoom < export_args.xyz_min_zoom) {
        export_args.xyz_max_zoom = export_args.xyz_min_zoom;
      }
      const int rc = orthofuse::RunExport(export_args);
      // The viewer learns of the new xyz/ zooms (report.html and index.html are rewritten).
      if (rc == 0 && export_args.xyz_min_zoom >= 0 && std::filesystem::exists(export_args.session_dir + "/index.html")) {
        orthofuse::WriteReportAfterExport(export_args.session_dir);
      }
      return rc;
    }
    return 1;
  });
}
