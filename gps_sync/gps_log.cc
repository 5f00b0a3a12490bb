#include "gps_sync/gps_log.h"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>

#include "gps_sync/csv_gps_reader.h"
#include "gps_sync/exif_gps_reader.h"
#include "gps_sync/gps_reader_util.h"
#include "gps_sync/gpx_reader.h"
#include "gps_sync/nmea_reader.h"
#include "gps_sync/srt_reader.h"
#include "gps_sync/video_telemetry.h"

namespace orthofuse {
namespace {

namespace fs = std::filesystem;

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

// A line "$" + 2-letter talker + 3-letter type + ",".
bool HasNmeaSentence(const std::string& head) {
  for (size_t at = head.find('$'); at != std::string::npos; at = head.find('$', at + 1)) {
    if ((at == 0 || head[at - 1] == '\n') && at + 6 < head.size() && head[at + 6] == ',' &&
        std::all_of(head.begin() + static_cast<std::ptrdiff_t>(at) + 1,
                    head.begin() + static_cast<std::ptrdiff_t>(at) + 6,
                    [](char c) { return std::isupper(static_cast<unsigned char>(c)) != 0; })) {
      return true;
    }
  }
  return false;
}

// An ISO BMFF (MP4/MOV) box type at offset 4, or Matroska's EBML magic.
bool IsVideoContainer(const std::string& head) {
  if (head.size() >= 4 && head.compare(0, 4, "\x1A\x45\xDF\xA3") == 0) return true;
  if (head.size() < 8) return false;
  const std::string box = head.substr(4, 4);
  return box == "ftyp" || box == "moov" || box == "mdat" || box == "wide" || box == "free";
}

std::optional<GpsLogFormat> VideoTelemetryFormat(const std::string& path) {
  switch (ProbeVideoTelemetry(path).kind) {
    case VideoTelemetryKind::kGpmf: return GpsLogFormat::kGpmf;
    case VideoTelemetryKind::kSubtitle: return GpsLogFormat::kSrtTrack;
    case VideoTelemetryKind::kNone: break;
  }
  return std::nullopt;
}

std::optional<GpsLogFormat> SniffContent(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot open file");
  std::string head(4096, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<size_t>(in.gcount()));
  if (head.size() >= 3 && head.compare(0, 3, "\xFF\xD8\xFF") == 0) return GpsLogFormat::kExif;
  if (IsVideoContainer(head)) return VideoTelemetryFormat(path);
  if (HasNmeaSentence(head)) return GpsLogFormat::kNmea;
  if (head.find("<gpx") != std::string::npos) return GpsLogFormat::kGpx;
  if (head.find("-->") != std::string::npos) return GpsLogFormat::kSrt;
  const std::string first = Lower(head.substr(0, head.find('\n')));
  if (first.find("time") != std::string::npos && first.find("lat") != std::string::npos &&
      first.find(',') != std::string::npos) {
    return GpsLogFormat::kCsv;
  }
  return std::nullopt;
}

bool HeadIsVideoContainer(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string head(16, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<size_t>(std::max<std::streamsize>(in.gcount(), 0)));
  return IsVideoContainer(head);
}

}  // namespace

const char* ToString(GpsLogFormat format) {
  switch (format) {
    case GpsLogFormat::kCsv: return "csv";
    case GpsLogFormat::kNmea: return "nmea";
    case GpsLogFormat::kSrt: return "srt";
    case GpsLogFormat::kGpx: return "gpx";
    case GpsLogFormat::kExif: return "exif";
    case GpsLogFormat::kGpmf: return "gpmf";
    case GpsLogFormat::kSrtTrack: return "srt-track";
  }
  return "unknown";
}

std::optional<GpsLogFormat> DetectGpsLogFormat(const std::string& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path, "no such file or folder");
  if (fs::is_directory(path, ec)) return GpsLogFormat::kExif;
  const std::string ext = Lower(fs::path(path).extension().string());
  if (ext == ".csv") return GpsLogFormat::kCsv;
  if (ext == ".nmea" || ext == ".nmea0183" || ext == ".nma") return GpsLogFormat::kNmea;
  if (ext == ".srt") return GpsLogFormat::kSrt;
  if (ext == ".gpx") return GpsLogFormat::kGpx;
  if (ext == ".jpg" || ext == ".jpeg") return GpsLogFormat::kExif;
  return SniffContent(path);
}

GpsLog ReadGpsLog(const std::string& path, const GpsReaderOptions& options) {
  const std::optional<GpsLogFormat> format = DetectGpsLogFormat(path);
  if (!format && HeadIsVideoContainer(path)) {
    // A video without a telemetry track (or one libavformat cannot open): say which.
    return ReadVideoTelemetry(path, options).log;
  }
  if (!format) {
    throw InputError(path, "unknown GPS log format; accepted: .csv (header time,lat,lon,alt"
                           "[,hacc,vacc]), NMEA 0183 (.nmea, .nmea0183, .txt of $ sentences), "
                           "DJI .srt, .gpx, .jpg/.jpeg with EXIF GPS, a folder of JPEGs, or a "
                           "video with a GoPro gpmd track or a DJI telemetry subtitle track");
  }
  switch (*format) {
    case GpsLogFormat::kCsv: return ReadCsvGpsLog(path, options);
    case GpsLogFormat::kNmea: return ReadNmeaLog(path, options);
    case GpsLogFormat::kSrt: return ReadSrtLog(path, options);
    case GpsLogFormat::kGpx: return ReadGpxLog(path, options);
    case GpsLogFormat::kExif: return ReadExifGpsLog(path, options);
    case GpsLogFormat::kGpmf:
    case GpsLogFormat::kSrtTrack: return ReadVideoTelemetry(path, options).log;
  }
  throw InputError(path, "unknown GPS log format");
}

}  // namespace orthofuse
