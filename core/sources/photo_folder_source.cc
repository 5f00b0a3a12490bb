#include "core/sources/photo_folder_source.h"

#include <glog/logging.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <system_error>
#include <vector>

#include "core/sources/frame_folder_source.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

// Reads `count` digits at text[*pos] into *value; false if any is not a digit.
bool ReadDigits(const std::string& text, size_t* pos, int count, int* value) {
  if (*pos + static_cast<size_t>(count) > text.size()) return false;
  *value = 0;
  for (int i = 0; i < count; ++i, ++*pos) {
    const char c = text[*pos];
    if (!std::isdigit(static_cast<unsigned char>(c))) return false;
    *value = *value * 10 + (c - '0');
  }
  return true;
}

bool ReadSeparator(const std::string& text, size_t* pos, const char* accepted) {
  if (*pos >= text.size()) return false;
  for (const char* a = accepted; *a != '\0'; ++a) {
    if (text[*pos] == *a) {
      ++*pos;
      return true;
    }
  }
  return false;
}

// "123" -> 123000000 ns; anything but 1..9 digits (after trimming) gives 0.
int64_t SubSecondNs(const std::string& sub_sec) {
  std::string digits;
  for (const char c : sub_sec) {
    if (std::isdigit(static_cast<unsigned char>(c))) {
      digits += c;
    } else if (!std::isspace(static_cast<unsigned char>(c))) {
      return 0;
    }
  }
  if (digits.empty()) return 0;
  digits.resize(9, '0');  // keep at most 9 digits, pad to nanoseconds
  return std::stoll(digits);
}

std::vector<std::string> ListJpegs(const std::string& folder) {
  std::vector<std::string> files;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(folder, ec)) {
    if (entry.is_regular_file(ec) && IsJpegPath(entry.path().string())) {
      files.push_back(entry.path().string());
    }
  }
  if (ec) throw InputError(folder, "cannot list the folder: " + ec.message());
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace

bool ParseExifDateTime(const std::string& date_time, const std::string& sub_sec,
                       TimestampNs* t_ns) {
  size_t pos = 0;
  while (pos < date_time.size() && std::isspace(static_cast<unsigned char>(date_time[pos]))) {
    ++pos;
  }
  int year = 0, month = 0, day = 0, hour = 0, minute = 0, second = 0;
  const bool parsed =
      ReadDigits(date_time, &pos, 4, &year) && ReadSeparator(date_time, &pos, ":-") &&
      ReadDigits(date_time, &pos, 2, &month) && ReadSeparator(date_time, &pos, ":-") &&
      ReadDigits(date_time, &pos, 2, &day) && ReadSeparator(date_time, &pos, " T") &&
      ReadDigits(date_time, &pos, 2, &hour) && ReadSeparator(date_time, &pos, ":") &&
      ReadDigits(date_time, &pos, 2, &minute) && ReadSeparator(date_time, &pos, ":") &&
      ReadDigits(date_time, &pos, 2, &second);
  if (!parsed) return false;
  for (; pos < date_time.size(); ++pos) {
    if (!std::isspace(static_cast<unsigned char>(date_time[pos])) && date_time[pos] != '\0') {
      return false;
    }
  }
  if (year < 1970 || month < 1 || month > 12 || day < 1 || day > 31 || hour > 23 ||
      minute > 59 || second > 60) {
    return false;
  }
  *t_ns = UtcToUnixNs(year, month, day, hour, minute, 0.0) + second * kNsPerSecond +
          SubSecondNs(sub_sec);
  return true;
}

bool ReadPhotoTime(const ImageMetadata& metadata, TimestampNs* t_v_ns) {
  const std::optional<std::string> date_time = metadata.Text("Exif.Photo.DateTimeOriginal");
  if (!date_time) return false;
  const std::string sub_sec = metadata.Text("Exif.Photo.SubSecTimeOriginal").value_or("");
  return ParseExifDateTime(*date_time, sub_sec, t_v_ns);
}

std::unique_ptr<FrameSource> OpenPhotoFolder(const std::string& folder,
                                             const FrameSourceOptions& options) {
  InputReport report;
  report.file = folder;
  std::vector<ImageEntry> entries;
  FrameSourceInfo info;
  info.kind = FrameSourceKind::kPhotoFolder;
  info.path = folder;
  std::vector<std::pair<int, int>> sizes;  // parallel to entries
  for (const std::string& file : ListJpegs(folder)) {
    const InputLocation where{file, 0, -1};
    try {
      const ImageMetadata md = ReadImageMetadata(file);
      TimestampNs t_ns = 0;
      if (!ReadPhotoTime(md, &t_ns)) {
        ReportSkip(&report, where, "no valid EXIF DateTimeOriginal, photo skipped");
        continue;
      }
      entries.push_back(ImageEntry{file, t_ns, where});
      sizes.emplace_back(md.width_px, md.height_px);
    } catch (const InputError& e) {
      ReportSkip(&report, where, std::string(e.what()) + "; photo skipped");
    }
  }
  for (const InputIssue& issue : report.issues) LOG(WARNING) << issue.ToString();
  if (entries.empty()) {
    throw InputError(folder, "no JPEG photo with a readable EXIF DateTimeOriginal (" +
                                 std::to_string(report.records_skipped) + " skipped)");
  }
  // Stable sort by time: ties keep file-name order. Sort indices to carry the sizes along.
  std::vector<size_t> order(entries.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return entries[a].t_v_ns < entries[b].t_v_ns;
  });
  std::vector<ImageEntry> sorted;
  sorted.reserve(entries.size());
  for (const size_t i : order) sorted.push_back(std::move(entries[i]));
  info.width_px = sizes[order.front()].first;
  info.height_px = sizes[order.front()].second;
  return std::make_unique<ImageListSource>(std::move(info), std::move(sorted), std::move(report),
                                           options);
}

}  // namespace orthofuse
