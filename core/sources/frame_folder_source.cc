#include "core/sources/frame_folder_source.h"

#include <glog/logging.h>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <system_error>

#include "core/sources/image_metadata.h"
#include "core/base/text.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

std::string SizeText(int width_px, int height_px) {
  return std::to_string(width_px) + "x" + std::to_string(height_px);
}

// Column indices of `file` and `time` in the header; throws when either is missing.
void ParseHeader(const std::string& line, const InputLocation& where, size_t* file_col,
                 size_t* time_col) {
  const std::vector<std::string> names = SplitCsv(line);
  const auto find = [&](const std::string& name) {
    for (size_t i = 0; i < names.size(); ++i) {
      std::string lower = names[i];
      std::transform(lower.begin(), lower.end(), lower.begin(),
                     [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
      if (lower == name) return i;
    }
    throw InputError(where, "header must name the columns 'file' and 'time' (e.g. "
                            "\"file,time\"), got \"" + line + "\"");
  };
  *file_col = find("file");
  *time_col = find("time");
}

}  // namespace

ImageListSource::ImageListSource(FrameSourceInfo info, std::vector<ImageEntry> entries,
                                 InputReport report, const FrameSourceOptions& options)
    : info_(std::move(info)),
      entries_(std::move(entries)),
      report_(std::move(report)),
      selector_(options) {
  info_.frame_count = static_cast<int64_t>(entries_.size());
  info_.frame_count_exact = true;
  if (entries_.empty()) return;
  if (options.reverse) {
    // Backwards on a forward-running clock: t' = first + last - t, so times still increase.
    const TimestampNs sum = entries_.front().t_v_ns + entries_.back().t_v_ns;
    std::reverse(entries_.begin(), entries_.end());
    for (ImageEntry& e : entries_) e.t_v_ns = sum - e.t_v_ns;
    reversed_ = true;
  }
  info_.first_t_v_ns = entries_.front().t_v_ns;
  info_.last_t_v_ns = entries_.back().t_v_ns;
  const DurationNs span_ns = info_.last_t_v_ns - info_.first_t_v_ns;
  if (entries_.size() > 1 && span_ns > 0) {
    info_.nominal_fps = static_cast<double>(entries_.size() - 1) / NsToSeconds(span_ns);
  }
  if (info_.width_px <= 0 || info_.height_px <= 0) {
    if (!ReadImageSize(entries_.front().path, &info_.width_px, &info_.height_px)) {
      info_.width_px = info_.height_px = 0;  // set by the first decoded frame
    }
  }
  LOG(INFO) << "Opened " << info_.BriefReport();
}

cv::Mat ImageListSource::Decode(const ImageEntry& entry) {
  cv::Mat image;
  try {
    image = cv::imread(entry.path, cv::IMREAD_COLOR | cv::IMREAD_IGNORE_ORIENTATION);
  } catch (const cv::Exception& e) {
    VLOG(1) << entry.path << ": " << e.what();
    image.release();
  }
  if (image.empty()) {
    ReportSkip(&report_, entry.where, "cannot decode image " + entry.path + ", skipped");
    LOG(WARNING) << entry.where.ToString() << ": cannot decode image " << entry.path;
    return cv::Mat();
  }
  if (info_.width_px <= 0 || info_.height_px <= 0) {
    info_.width_px = image.cols;
    info_.height_px = image.rows;
  } else if (image.cols != info_.width_px || image.rows != info_.height_px) {
    ReportSkip(&report_, entry.where,
               "image " + entry.path + " is " + SizeText(image.cols, image.rows) +
                   ", the source's frames are " + SizeText(info_.width_px, info_.height_px) +
                   ", skipped");
    return cv::Mat();
  }
  return image;
}

bool ImageListSource::Next(Frame* frame) {
  while (next_ < entries_.size()) {
    const size_t index = next_++;
    const ImageEntry& entry = entries_[index];
    const FrameSelector::Decision decision = selector_.Consider(entry.t_v_ns);
    if (decision == FrameSelector::Decision::kStop) {
      next_ = entries_.size();
      return false;
    }
    if (decision == FrameSelector::Decision::kSkip) continue;
    cv::Mat image = Decode(entry);
    if (image.empty()) continue;
    frame->index = static_cast<int64_t>(reversed_ ? entries_.size() - 1 - index : index);
    frame->t_v_ns = entry.t_v_ns;
    frame->image = image;
    frame->name = entry.path;
    selector_.Yielded();
    ++report_.records_used;
    return true;
  }
  return false;
}

bool ReadImageSize(const std::string& path, int* width_px, int* height_px) {
  try {
    const ImageMetadata md = ReadImageMetadata(path);
    if (md.width_px <= 0 || md.height_px <= 0) return false;
    *width_px = md.width_px;
    *height_px = md.height_px;
    return true;
  } catch (const InputError&) {
    return false;
  }
}

std::vector<ImageEntry> ReadFramesCsv(const std::string& csv_path, InputReport* report) {
  report->file = csv_path;
  std::ifstream in(csv_path);
  if (!in) throw InputError(csv_path, "cannot open frames.csv");
  const fs::path dir = fs::path(csv_path).parent_path();
  std::vector<ImageEntry> entries;
  size_t file_col = 0, time_col = 0, columns = 0;
  bool have_header = false;
  std::string line;
  for (int64_t number = 1; std::getline(in, line); ++number) {
    line = Trim(line);
    if (line.empty() || line[0] == '#') continue;
    const InputLocation where{csv_path, number, -1};
    if (!have_header) {
      ParseHeader(line, where, &file_col, &time_col);
      columns = std::max(file_col, time_col) + 1;
      have_header = true;
      continue;
    }
    const std::vector<std::string> fields = SplitCsv(line);
    TimestampNs t_ns = 0;
    if (fields.size() < columns || fields[file_col].empty()) {
      report->Skip(number, "expected the columns file,time, got \"" + line + "\"");
    } else if (!ParseSeconds(fields[time_col], &t_ns)) {
      report->Skip(number, "bad time \"" + fields[time_col] + "\" (decimal seconds)");
    } else if (!entries.empty() && t_ns <= entries.back().t_v_ns) {
      report->Skip(number, "time " + fields[time_col] + " s is not after the previous line's " +
                               FormatSeconds(entries.back().t_v_ns) + " s");
    } else {
      const fs::path file = dir / fields[file_col];
      std::error_code ec;
      if (!fs::is_regular_file(file, ec)) {
        report->Skip(number, "no such image file " + file.string());
      } else {
        entries.push_back(ImageEntry{file.string(), t_ns, where});
      }
    }
  }
  if (!have_header) throw InputError(csv_path, "empty frames.csv: no header 'file,time'");
  if (entries.empty()) {
    throw InputError(csv_path, "no usable frame line (" + std::to_string(report->records_skipped) +
                                   " skipped" +
                                   (report->issues.empty()
                                        ? std::string()
                                        : "; first: " + report->issues.front().ToString()) +
                                   ")");
  }
  for (const InputIssue& issue : report->issues) LOG(WARNING) << issue.ToString();
  return entries;
}

std::unique_ptr<FrameSource> OpenFrameFolder(const std::string& path,
                                             const FrameSourceOptions& options) {
  std::error_code ec;
  const bool is_dir = fs::is_directory(path, ec);
  const std::string csv = is_dir ? (fs::path(path) / "frames.csv").string() : path;
  InputReport report;
  std::vector<ImageEntry> entries = ReadFramesCsv(csv, &report);
  FrameSourceInfo info;
  info.kind = FrameSourceKind::kFrameFolder;
  info.path = is_dir ? path : fs::path(path).parent_path().string();
  return std::make_unique<ImageListSource>(std::move(info), std::move(entries),
                                           std::move(report), options);
}

}  // namespace orthofuse
