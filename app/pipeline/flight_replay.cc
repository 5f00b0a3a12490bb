#include "app/pipeline/flight_replay.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "app/pipeline/input_summary.h"
#include "gps_sync/gps_log.h"
#include "core/base/io_error.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

// The GPS log a run uses: `gps`, else the input's log with the most fixes (photo folders:
// their EXIF fixes).
GpsLog PickGpsLog(const ReplayRequest& request, const InputSummary& summary, const AppConfig& config,
                  std::string* path) {
  if (!request.gps.empty()) {
    *path = request.gps;
    return ReadGpsLog(request.gps, config.gps);
  }
  const GpsSummary* best = nullptr;
  for (const GpsSummary& g : summary.gps) {
    if (!g.error.empty() || g.log.fixes.empty()) continue;
    if (best == nullptr || g.log.fixes.size() > best->log.fixes.size()) best = &g;
  }
  if (best == nullptr) {
    std::string why = summary.gps.empty() ? "no GPS log found" : "no GPS log with fixes";
    for (const GpsSummary& g : summary.gps) {
      if (!g.error.empty()) why += "; " + g.path + ": " + g.error;
    }
    throw InputError(request.input, why + " (run needs GPS to georeference the map: give one with --gps FILE)");
  }
  *path = best->path;
  return best->log;
}

void PrepareSessionFolder(const ReplayRequest& request) {
  std::error_code ec;
  if (fs::exists(request.out_dir, ec) && !fs::is_empty(request.out_dir, ec) && !request.force) {
    throw InputError(request.out_dir, "the session folder is not empty (use --force to write into it)");
  }
  fs::create_directories(request.out_dir, ec);
  if (ec) throw IoError(request.out_dir, "cannot create the session folder: " + ec.message());
}

}  // namespace

ReplayResult ReplayFlight(const ReplayRequest& request, const AppConfig& config, PipelineListener listener) {
  const std::string camera = request.camera.empty() ? config.camera.profile : request.camera;
  const InputSummary summary = SummariseInput(request.input, camera, config);
  if (!summary.frames) throw InputError(request.input, "run needs frames (a flight folder, video, photo or NPU folder)");
  if (!summary.camera) {
    throw InputError(request.input, "no camera model: " + summary.camera_text +
                                        " (give one with --camera PROFILE or a camera YAML file)");
  }
  std::string gps_path;
  GpsLog log = PickGpsLog(request, summary, config, &gps_path);
  PrepareSessionFolder(request);

  ReplayResult result;
  result.photos = summary.frames->kind == FrameSourceKind::kPhotoFolder;
  PipelineSetup setup;
  setup.mode = result.photos ? PipelineSetup::Mode::kPhotos : PipelineSetup::Mode::kVideo;
  setup.camera = *summary.camera;
  setup.out_dir = request.out_dir;
  setup.gsd_m = request.gsd_m;
  setup.deterministic = request.deterministic;
  setup.total_frames = summary.frames->frame_count;
  setup.progress_every_frames = result.photos ? 10 : 100;
  setup.reopen_photos = [&] { return OpenFrameSource(request.input, config.frames); };
  MappingPipeline pipeline(config, setup);
  pipeline.AddListener(listener);

  const GpsFix& first = log.fixes.front();
  const int epsg = config.map.Epsg() != 0 ? config.map.Epsg() : UtmProjection::ForFirstFix(first.lat_deg, first.lon_deg).epsg();
  char header[512];
  std::snprintf(header, sizeof(header), "%s, %s\n  camera: %s\n  GPS: %s (%zu fixes, %s), ENU origin %.7f %.7f, EPSG:%d",
                summary.kind.c_str(), summary.frames->BriefReport().c_str(), summary.camera_text.c_str(),
                gps_path.c_str(), log.fixes.size(), log.format.c_str(), first.lat_deg, first.lon_deg, epsg);
  listener(MilestoneEvent{header});
  for (const GpsFix& f : log.fixes) pipeline.PushGpsFix(f);

  std::unique_ptr<FrameSource> source = OpenFrameSource(request.input, config.frames);
  Frame frame;
  int64_t n = 0;
  while ((request.max_frames < 0 || n < request.max_frames) && source->Next(&frame)) {
    ++n;
    if (!pipeline.PushFrame(frame)) break;
  }
  result.pipeline = pipeline.Finish();
  return result;
}

}  // namespace orthofuse
