#pragma once

#include <optional>
#include <string>

#include "gps_sync/gps_fix.h"
#include "gps_sync/gps_reader_options.h"

namespace orthofuse {

// The GPS log formats orthofuse reads, one reader each.
enum class GpsLogFormat {
  kCsv,   // csv_gps_reader.h
  kNmea,  // nmea_reader.h
  kSrt,   // srt_reader.h (DJI telemetry subtitles)
  kGpx,   // gpx_reader.h
  kExif,  // exif_gps_reader.h (one JPEG or a folder of JPEGs)
  kGpmf,      // video_telemetry.h: a video (MP4/MOV) with a GoPro gpmd track
  kSrtTrack,  // video_telemetry.h: a video (MP4/MOV/MKV) with a telemetry subtitle track
};

// "csv", "nmea", "srt", "gpx", "exif", "gpmf", "srt-track": the same string as
// GpsLog::format.
const char* ToString(GpsLogFormat format);

// The format of `path`: a folder → kExif; else by extension (.csv; .nmea, .nmea0183, .nma;
// .srt; .gpx; .jpg, .jpeg; any case), where .txt and unknown extensions are recognised by
// their first 4 KiB (JPEG magic, "<gpx"/"<?xml", "$xxGGA"-style sentences, "-->" subtitle
// times, a header with time,lat,lon). A video container (ISO BMFF "ftyp"/"moov"/"mdat"
// box, Matroska EBML magic) is kGpmf or kSrtTrack when it holds such a telemetry track
// (ProbeVideoTelemetry: its header only), else nullopt: a video without telemetry is no
// GPS log. nullopt when nothing matches. Throws InputError when `path` does not exist or
// cannot be opened.
std::optional<GpsLogFormat> DetectGpsLogFormat(const std::string& path);

// Reads any supported GPS log into time-sorted fixes with a report of what was skipped.
// Throws InputError naming the file when the format is unknown (listing the accepted
// formats), the file cannot be read, or it gives no fix (see each reader). Thread-safe.
//
//   GpsLog log = ReadGpsLog("flight/DJI_0001.SRT", GpsReaderOptions());
//   LOG(INFO) << log.report.BriefReport();
GpsLog ReadGpsLog(const std::string& path, const GpsReaderOptions& options);

}  // namespace orthofuse
