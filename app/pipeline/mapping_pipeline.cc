#include "app/pipeline/mapping_pipeline.h"

#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>

#include "app/pipeline/mosaic_backend.h"
#include "core/slam/photo_aligner.h"
#include "core/slam/slam_system.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

void CheckSetup(const AppConfig& config, const PipelineSetup& setup) {
  std::string reason;
  if (!config.pipeline.Check(&reason)) throw InputError(config.source, "pipeline." + reason);
  if (setup.progress_every_frames < 1) throw InputError("pipeline", "progress_every_frames must be >= 1");
  if (setup.mode == PipelineSetup::Mode::kPhotos && !setup.reopen_photos) {
    throw InputError("pipeline", "photo mode needs reopen_photos");
  }
}

// The session's ENU origin: the earliest fix.
Geodetic OriginOf(const std::vector<GpsFix>& fixes) {
  const GpsFix& first = *std::min_element(fixes.begin(), fixes.end(),
                                          [](const GpsFix& a, const GpsFix& b) { return a.t_g_ns < b.t_g_ns; });
  return Geodetic{first.lat_deg, first.lon_deg, std::isfinite(first.alt_m) ? first.alt_m : 0.0};
}

}  // namespace

MappingPipeline::MappingPipeline(const AppConfig& config, PipelineSetup setup)
    : config_(config), setup_(std::move(setup)), start_(Clock::now()),
      queue_(static_cast<size_t>(std::max(1, config.pipeline.keyframe_queue))) {
  CheckSetup(config_, setup_);
  if (setup_.mode == PipelineSetup::Mode::kVideo) {
    SlamOptions slam_options = config_.slam;
    slam_options.deterministic = slam_options.deterministic || setup_.deterministic;
    slam_ = std::make_unique<Slam>(setup_.camera, slam_options);
    // The hooks reach the back end once it exists (it needs a first fix for its ENU frame).
    slam_->SetBaExtensionFactory([this](int map_id, const std::map<int64_t, TimestampNs>& times)
                                     -> std::unique_ptr<BundleAdjustmentExtension> {
      MosaicBackend* b = backend_ready_.load();
      return b == nullptr ? nullptr : b->MakeBaFactory()(map_id, times);
    });
    slam_->SetPositionPredictor([this](int map_id, TimestampNs t, Eigen::Vector3d* p_local) {
      MosaicBackend* b = backend_ready_.load();
      return b != nullptr && b->MakePredictor()(map_id, t, p_local);
    });
    backend_thread_ = std::thread([this] { BackendLoop(); });
  } else {
    aligner_ = std::make_unique<PhotoAligner>(setup_.camera, PhotoAlignerOptions{});
  }
}

MappingPipeline::~MappingPipeline() {
  queue_.Close();
  if (backend_thread_.joinable()) backend_thread_.join();
}

void MappingPipeline::AddListener(PipelineListener listener) {
  std::lock_guard<std::mutex> lock(listeners_mutex_);
  listeners_.push_back(std::move(listener));
}

void MappingPipeline::Emit(const PipelineEvent& event) {
  std::lock_guard<std::mutex> lock(listeners_mutex_);
  record_.OnEvent(event);
  for (const PipelineListener& l : listeners_) l(event);
}

void MappingPipeline::PushGpsFix(const GpsFix& fix) {
  std::lock_guard<std::mutex> lock(fixes_mutex_);
  if (backend_) {
    backend_->AddFixes({fix});
  } else {
    fixes_.push_back(fix);
  }
}

// Creates the back end from the fixes pushed so far; false while there is none.
bool MappingPipeline::EnsureBackend() {
  std::lock_guard<std::mutex> lock(fixes_mutex_);
  if (backend_) return true;
  if (fixes_.empty()) return false;
  const LocalEnu enu(OriginOf(fixes_));
  const Geodetic& o = enu.origin();
  const int epsg = config_.map.Epsg() != 0 ? config_.map.Epsg() : UtmProjection::ForFirstFix(o.lat_deg, o.lon_deg).epsg();
  std::sort(fixes_.begin(), fixes_.end(), [](const GpsFix& a, const GpsFix& b) { return a.t_g_ns < b.t_g_ns; });
  const bool photos = setup_.mode == PipelineSetup::Mode::kPhotos;
  backend_ = std::make_unique<MosaicBackend>(config_, setup_.camera, enu, epsg, fixes_, photos, setup_.out_dir,
                                             setup_.gsd_m, [this](const PipelineEvent& e) { Emit(e); });
  if (photos) backend_->HoldMosaic(true);
  backend_ready_.store(backend_.get());
  return true;
}

bool MappingPipeline::Failed() const {
  std::lock_guard<std::mutex> lock(error_mutex_);
  return backend_error_ != nullptr;
}

void MappingPipeline::HandleOnBackend(KeyframeMessage m) {
  if (!EnsureBackend()) {
    held_.push_back(std::move(m));  // no fix yet: no ENU frame to georeference in
    return;
  }
  for (KeyframeMessage& h : held_) backend_->Handle(h);
  held_.clear();
  backend_->Handle(m);
}

void MappingPipeline::BackendLoop() {
  try {
    while (std::optional<KeyframeMessage> m = queue_.Pop()) HandleOnBackend(std::move(*m));
  } catch (...) {
    {
      std::lock_guard<std::mutex> lock(error_mutex_);
      backend_error_ = std::current_exception();
    }
    queue_.Close();  // unblocks PushFrame; the SLAM's messages are dropped from now on
  }
}

bool MappingPipeline::PushFrame(const Frame& frame) {
  if (Failed()) return false;
  if (frames_ == 0) first_frame_ = Clock::now();
  ++frames_;
  if (aligner_) {
    PushPhoto(frame);
  } else {
    const TrackingState state = slam_->Track(frame);
    const std::string text = ToString(state);
    const int map_id = slam_->current_map_id();
    Emit(FrameEvent{frame.index, frame.t_v_ns, text, map_id});
    if (text != last_state_) {
      Emit(TrackingEvent{frame.index, frame.t_v_ns, text, map_id});
      last_state_ = text;
    }
    for (KeyframeMessage& m : slam_->TakeMessages()) {
      if (!queue_.Push(std::move(m))) break;
    }
  }
  if (frames_ % setup_.progress_every_frames == 0) {
    const int64_t keyframes = slam_ ? slam_->Stats().keyframes : static_cast<int64_t>(photos_added_.size());
    Emit(ProgressEvent{frames_, setup_.total_frames, keyframes, 0, frames_ / SecondsSince(first_frame_), false});
  }
  return !Failed();
}

PipelineResult MappingPipeline::Finish() {
  if (finished_) throw std::logic_error("MappingPipeline::Finish called twice");
  finished_ = true;
  PipelineResult r;
  r.frames = frames_;
  if (slam_) {
    r.slam_s = frames_ > 0 ? SecondsSince(first_frame_) : 0.0;
    slam_->Finish();
    for (KeyframeMessage& m : slam_->TakeMessages()) queue_.Push(std::move(m));
    queue_.Close();
    backend_thread_.join();
    {
      std::lock_guard<std::mutex> lock(error_mutex_);
      if (backend_error_) std::rethrow_exception(backend_error_);
    }
    r.slam_report = slam_->Stats().BriefReport();
  } else {
    FinishPhotos();
    r.slam_s = frames_ > 0 ? SecondsSince(first_frame_) : 0.0;
  }
  if (!backend_ && !EnsureBackend()) {
    r.no_georeference_reason = "no GPS fix was given";
    r.wall_s = SecondsSince(start_);
    WriteRecord(r);
    return r;
  }
  if (aligner_ == nullptr) {
    for (KeyframeMessage& h : held_) backend_->Handle(h);
    held_.clear();
  }
  backend_->Finish();
  backend_->WriteOutputs(setup_.out_dir);
  r.keyframes = backend_->keyframes();
  r.keyframes_in_mosaic = backend_->keyframes_in_mosaic();
  r.redundant = backend_->redundant();
  r.georeference = backend_->published();
  r.georeferenced = r.georeference.valid;
  r.no_georeference_reason = backend_->NoGeoreferenceReason();
  r.backend_report = backend_->Report();
  r.backend_busy_s = backend_->busy_s();
  r.final_pass_s = backend_->final_s();
  r.tiles = backend_->session() ? static_cast<int64_t>(backend_->session()->num_tiles()) : 0;
  r.wall_s = SecondsSince(start_);
  Emit(ProgressEvent{frames_, setup_.total_frames, r.keyframes, r.keyframes_in_mosaic,
                     frames_ / std::max(1e-9, r.slam_s), true});
  Emit(TimingEvent{"slam", r.slam_s});
  Emit(TimingEvent{"back end (flight)", r.backend_busy_s});
  Emit(TimingEvent{"final pass", r.final_pass_s});
  Emit(TimingEvent{"total", r.wall_s});
  WriteRecord(r);
  return r;
}

void MappingPipeline::WriteRecord(const PipelineResult& result) {
  std::lock_guard<std::mutex> lock(listeners_mutex_);  // no event arrives after Finish, but be sure
  const std::string dir = setup_.out_dir + "/";
  record_.WriteFramesCsv(dir + "frames.csv");
  record_.WriteFootprints(dir + "footprints.geojson");
  SessionRecord::WriteCamera(setup_.camera, dir + "camera.yaml");
  record_.WriteStats(result, dir + "stats.json");
}

}  // namespace orthofuse
