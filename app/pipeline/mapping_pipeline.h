#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "app/pipeline/app_config.h"
#include "app/pipeline/events.h"
#include "app/pipeline/session_record.h"
#include "core/base/bounded_queue.h"
#include "core/geometry/camera.h"
#include "core/slam/keyframe_message.h"
#include "core/sources/frame_source.h"
#include "gps_sync/gps_fix.h"
#include "gps_sync/time_sync.h"

namespace orthofuse {

class MosaicBackend;
class PhotoAligner;
class Slam;

// How a MappingPipeline is set up for one session.
struct PipelineSetup {
  enum class Mode {
    kVideo,   // frames of a flight: the feature SLAM tracks them (t_vg estimated)
    kPhotos,  // a photo survey: each photo has its own fix (t_vg = 0); the photo aligner
  };
  Mode mode = Mode::kVideo;
  Camera camera;
  std::string out_dir;       // the session folder (exists, writable)
  double gsd_m = 0;          // mosaic GSD, m; 0 = the tile level at the keyframes' median GSD
  bool deterministic = false;  // SLAM local mapping inline (same input, same result)
  int64_t total_frames = -1;   // for progress, -1 unknown (a stream)
  int progress_every_frames = 100;  // a ProgressEvent every this many frames, >= 1
  // Photo mode: opens the photos again for the blend (only features are kept while the
  // photos are aligned). Required in photo mode.
  std::function<std::unique_ptr<FrameSource>()> reopen_photos;
};

// What a finished pipeline reports.
struct PipelineResult {
  int64_t frames = 0;               // frames (photos) pushed
  int64_t keyframes = 0;            // keyframes (aligned photos) that reached the back end
  int64_t keyframes_in_mosaic = 0;  // blended
  int64_t redundant = 0;            // left out as redundant views
  bool georeferenced = false;       // a georeference was published
  std::string no_georeference_reason;  // why not (when !georeferenced)
  Georeference georeference;        // the final one
  std::string slam_report;          // the SLAM's (or photo aligner's) one-line summary
  std::string backend_report;       // multi-line: sync, mosaic, left out, ground, back-end time
  double wall_s = 0;                // from construction to the end of Finish()
  double slam_s = 0;                // frames pushed through the SLAM, wall
  double backend_busy_s = 0;        // back end busy during the flight
  double final_pass_s = 0;          // the back end's final pass
  int64_t tiles = 0;                // tiles in the mosaic
};

// The mapping pipeline: frames and GPS fixes in, events and a session folder out. Every front
// end drives the same object: a file replay (`run`), a live stream, a photo folder.
//
//   MappingPipeline pipeline(config, setup);
//   pipeline.AddListener([](const PipelineEvent& e) { ... });
//   for (const GpsFix& f : log.fixes) pipeline.PushGpsFix(f);
//   while (source->Next(&frame)) if (!pipeline.PushFrame(frame)) break;
//   PipelineResult r = pipeline.Finish();  // writes tiles, mosaic.vrt, keyframes.csv, sync.json
//
// Threads: PushFrame runs the tracker in the caller's thread (the tracking stage); the SLAM's
// local mapper and the back end (time sync, ground model, mosaic) have threads of their own,
// fed through bounded queues (PipelineOptions::keyframe_queue: a full queue blocks
// PushFrame, a replay's back-pressure). PushGpsFix may be called from any thread, before or
// during the frames; the session's ENU origin and map CRS come from the earliest fix pushed
// before the first keyframe reaches the back end. AddListener before the first push.
// A back-end failure stops the pipeline: PushFrame returns false, and Finish() rethrows it.
class MappingPipeline {
 public:
  // Throws InputError when the options fail their checks.
  MappingPipeline(const AppConfig& config, PipelineSetup setup);
  ~MappingPipeline();
  MappingPipeline(const MappingPipeline&) = delete;
  MappingPipeline& operator=(const MappingPipeline&) = delete;

  void AddListener(PipelineListener listener);
  void PushGpsFix(const GpsFix& fix);
  // Video: tracks the frame now. Photos: extracts its features (the photo needs a fix pushed
  // before with its file name, or one within 1 s of its time). False once the back end failed.
  bool PushFrame(const Frame& frame);
  // Ends the input: the SLAM's last keyframes, the final georeference and pass, every tile,
  // mosaic.vrt, keyframes.csv, sync.json, and the record (SessionRecord). Rethrows a back-end failure. Call once.
  PipelineResult Finish();

  // The run's record so far (frames, footprints, warnings). Only after Finish().
  const SessionRecord& record() const { return record_; }

 private:
  void Emit(const PipelineEvent& event);
  void BackendLoop();
  void HandleOnBackend(KeyframeMessage m);
  bool EnsureBackend();
  bool Failed() const;
  void PushPhoto(const Frame& frame);
  void FinishPhotos();
  void WriteRecord(const PipelineResult& result);
  const GpsFix* FixForPhoto(const Frame& frame) const;

  const AppConfig& config_;
  PipelineSetup setup_;
  std::chrono::steady_clock::time_point start_;
  std::mutex listeners_mutex_;  // serialises events and guards listeners_
  std::vector<PipelineListener> listeners_;
  SessionRecord record_;  // frames.csv, footprints.geojson, camera.yaml, stats.json (under listeners_mutex_)
  mutable std::mutex fixes_mutex_;  // guards fixes_ and backend creation
  std::vector<GpsFix> fixes_;       // pushed before the back end exists (then handed to it)
  std::unique_ptr<MosaicBackend> backend_;
  std::atomic<MosaicBackend*> backend_ready_{nullptr};  // for the SLAM's hooks
  std::vector<KeyframeMessage> held_;  // keyframes that came before any fix (back-end thread)
  std::unique_ptr<Slam> slam_;
  std::unique_ptr<PhotoAligner> aligner_;
  std::vector<int64_t> photos_added_;  // photo mode: frame indices the aligner took
  BoundedQueue<KeyframeMessage> queue_;
  std::thread backend_thread_;
  mutable std::mutex error_mutex_;
  std::exception_ptr backend_error_;
  int64_t frames_ = 0;
  std::string last_state_;
  std::chrono::steady_clock::time_point first_frame_;
  bool finished_ = false;
};

}  // namespace orthofuse
