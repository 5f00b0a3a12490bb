#include "core/sources/frame_source.h"

#include <glog/logging.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <system_error>
#include <vector>

#include "core/sources/frame_folder_source.h"
#include "core/sources/npu_dataset.h"
#include "core/sources/photo_folder_source.h"
#include "core/sources/video_source.h"

namespace orthofuse {

const char* ToString(FrameSourceKind kind) {
  switch (kind) {
    case FrameSourceKind::kVideo: return "video";
    case FrameSourceKind::kFrameFolder: return "frame-folder";
    case FrameSourceKind::kPhotoFolder: return "photo-folder";
    case FrameSourceKind::kNpuDataset: return "npu-dataset";
    case FrameSourceKind::kLive: return "live";
  }
  return "unknown";
}
namespace {

namespace fs = std::filesystem;

constexpr char kAcceptedLayouts[] =
    "accepted: a video file (.mp4, .mov, .avi, .mkv, ...); a frames.csv file or a folder "
    "with frames.csv (header file,time); a flight folder with one video.* file or frames/ + "
    "frames.csv; an NPU Drone-Map dataset folder (config.cfg, trajectory.txt, rgb/); a folder "
    "of JPEG photos with EXIF DateTimeOriginal";

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

bool IsFile(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);
}

bool IsDir(const fs::path& p) {
  std::error_code ec;
  return fs::is_directory(p, ec);
}

// The flight folder's video.* files (video.mp4, video.MOV, ...).
std::vector<fs::path> FlightVideos(const fs::path& dir) {
  std::vector<fs::path> videos;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (entry.is_regular_file(ec) && Lower(entry.path().stem().string()) == "video") {
      videos.push_back(entry.path());
    }
  }
  std::sort(videos.begin(), videos.end());
  return videos;
}

bool HasJpeg(const fs::path& dir) {
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (entry.is_regular_file(ec) && IsJpegPath(entry.path().string())) return true;
  }
  return false;
}

std::unique_ptr<FrameSource> OpenFolder(const fs::path& dir, const FrameSourceOptions& options) {
  const std::string path = dir.string();
  if (IsFile(dir / "frames.csv")) return OpenFrameFolder(path, options);
  if (IsFile(dir / "config.cfg") && IsFile(dir / "trajectory.txt") && IsDir(dir / "rgb")) {
    return OpenNpuDataset(path, options);
  }
  const std::vector<fs::path> videos = FlightVideos(dir);
  if (videos.size() == 1) return std::make_unique<VideoSource>(videos[0].string(), options);
  if (videos.size() > 1) {
    throw InputError(path, "flight folder has " + std::to_string(videos.size()) +
                               " video.* files (" + videos[0].filename().string() + ", " +
                               videos[1].filename().string() + ", ...); keep one");
  }
  if (HasJpeg(dir)) return OpenPhotoFolder(path, options);
  throw InputError(path, std::string("folder is not a frame source; ") + kAcceptedLayouts);
}

void AddIssue(InputReport* report, const InputLocation& where, const std::string& message) {
  if (report->issues.size() >= InputReport::kMaxIssues) return;
  report->issues.push_back(InputIssue{where, message});
}

}  // namespace

std::string FrameSourceInfo::BriefReport() const {
  char buffer[256];
  std::snprintf(buffer, sizeof(buffer), "%dx%d%s, %.3f fps, t_v %s..%s s", width_px, height_px,
                mixed_sizes ? " (most; sizes differ)" : "",
                nominal_fps, FormatSeconds(first_t_v_ns).c_str(),
                FormatSeconds(last_t_v_ns).c_str());
  std::string count = frame_count < 0 ? "unknown number of" : std::to_string(frame_count);
  if (!frame_count_exact && frame_count >= 0) count += " (approx.)";
  return std::string(ToString(kind)) + " " + path + ": " + count + " frames, " + buffer +
         (codec.empty() ? "" : ", " + codec);
}

std::unique_ptr<FrameSource> OpenFrameSource(const std::string& path,
                                             const FrameSourceOptions& options) {
  std::string reason;
  if (!options.Check(&reason)) throw InputError(path, "bad frame source options: " + reason);
  const fs::path p(path);
  std::error_code ec;
  if (!fs::exists(p, ec)) {
    throw InputError(path, std::string("no such file or folder; ") + kAcceptedLayouts);
  }
  if (IsDir(p)) return OpenFolder(p, options);
  const std::string name = Lower(p.filename().string());
  if (name == "frames.csv" || Lower(p.extension().string()) == ".csv") {
    return OpenFrameFolder(path, options);
  }
  if (name == "config.cfg") return OpenNpuDataset(p.parent_path().string(), options);
  if (IsJpegPath(path)) {
    throw InputError(path, std::string("a single photo is not a frame source; ") +
                               kAcceptedLayouts);
  }
  try {
    return std::make_unique<VideoSource>(path, options);
  } catch (const InputError& e) {
    std::string what = e.what();
    const std::string prefix = e.where().ToString() + ": ";
    if (what.compare(0, prefix.size(), prefix) == 0) what.erase(0, prefix.size());
    throw InputError(e.where(), what + "; " + kAcceptedLayouts);
  }
}

void ReportSkip(InputReport* report, const InputLocation& where, const std::string& message) {
  ++report->records_skipped;
  AddIssue(report, where, message);
}

void ReportWarn(InputReport* report, const InputLocation& where, const std::string& message) {
  AddIssue(report, where, message);
}

bool IsJpegPath(const std::string& path) {
  const std::string ext = Lower(fs::path(path).extension().string());
  return ext == ".jpg" || ext == ".jpeg";
}

}  // namespace orthofuse
