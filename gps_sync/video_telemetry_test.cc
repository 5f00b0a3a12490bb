#include "gps_sync/video_telemetry.h"

extern "C" {
#include <libavformat/avformat.h>
}

#include <gtest/gtest.h>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <optional>
#include <cstring>
#include <filesystem>
#include <regex>

#include "gps_sync/gpmf_test_util.h"
#include "gps_sync/gps_log.h"
#include "gps_sync/srt_reader.h"
#include "tests/testing.h"

namespace orthofuse {
namespace {

using namespace gpmf_testing;  // NOLINT: test-only builders
using ::orthofuse::testing::MakeTempDir;
using ::orthofuse::testing::WriteFile;

bool HaveFfmpeg() { return std::system("command -v ffmpeg >/dev/null 2>&1") == 0; }

// A 2 s, 10 fps, 64x48 MPEG-4 video written by OpenCV (no ffmpeg program needed).
std::string WritePlainVideo(const std::string& path) {
  cv::VideoWriter writer(path, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('m', 'p', '4', 'v'), 10.0,
                         cv::Size(64, 48));
  EXPECT_TRUE(writer.isOpened()) << path;
  for (int k = 0; k < 20; ++k) writer.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar(10 * k, 50, 0)));
  return path;
}

// One DJI Mavic 2 style subtitle block.
std::string DjiBlock(int index, int start_ms, const std::string& body) {
  char times[80];
  std::snprintf(times, sizeof(times), "00:00:%02d,%03d --> 00:00:%02d,%03d", start_ms / 1000,
                start_ms % 1000, (start_ms + 400) / 1000, (start_ms + 400) % 1000);
  return std::to_string(index) + "\n" + times + "\n" + body + "\n\n";
}

std::string DjiBody(int k) {
  char body[300];
  std::snprintf(body, sizeof(body),
                "<font size=\"36\">FrameCnt : %d, DiffTime : 33ms\n2020-04-02 15:19:%02d,720,764\n"
                "[iso : 100] [shutter : 1/640.0] [latitude: %.6f] [longtitude: %.6f] "
                "[rel_alt: %.3f abs_alt: %.3f] </font>",
                k + 1, 50 + k, 31.451234 + 1e-4 * k, 74.391234 - 1e-4 * k, 20.0 + k,
                213.98 + k);
  return body;
}

// Subtitle starts of the blocks; block 4 (1.2 s) is garbage.
const int kStartsMs[5] = {0, 400, 800, 1200, 1600};

TEST(VideoTelemetry, DjiSubtitleTrackInMp4) {
  if (!HaveFfmpeg()) GTEST_SKIP() << "the ffmpeg program is absent (scripts/install-deps.sh installs it)";
  const std::string dir = MakeTempDir("telemetry");
  std::string srt;
  for (int k = 0; k < 5; ++k) {
    srt += DjiBlock(k + 1, kStartsMs[k], k == 3 ? "%%% garbage @@@ 12,,x" : DjiBody(k));
  }
  WriteFile(dir + "/DJI_0001.SRT", srt);
  const std::string video = dir + "/DJI_0001.MP4";
  const std::string cmd = "ffmpeg -v error -y -f lavfi -i color=c=gray:s=64x48:r=10:d=2 -i " + dir +
                          "/DJI_0001.SRT -map 0:v -map 1:s -c:v mpeg4 -c:s mov_text "
                          "-metadata creation_time=2020-04-02T15:19:58.000000Z " + video;
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;

  EXPECT_EQ(DetectGpsLogFormat(video), GpsLogFormat::kSrtTrack);
  const VideoTelemetry t = ReadVideoTelemetry(video, GpsReaderOptions());
  EXPECT_EQ(t.probe.codec, "mov_text");
  ASSERT_TRUE(t.probe.creation_time_ns.has_value()) << t.probe.creation_time_text;
  EXPECT_EQ(*t.probe.creation_time_ns, UtcToUnixNs(2020, 4, 2, 15, 19, 58.0));

  const GpsLog log = ReadGpsLog(video, GpsReaderOptions());
  EXPECT_EQ(log.format, "srt-track");
  ASSERT_EQ(log.fixes.size(), 4u);
  const int good[4] = {0, 1, 2, 4};
  for (int i = 0; i < 4; ++i) {
    const int k = good[i];
    const GpsFix& f = log.fixes[static_cast<size_t>(i)];
    EXPECT_NEAR(f.lat_deg, 31.451234 + 1e-4 * k, 1e-9);
    EXPECT_NEAR(f.lon_deg, 74.391234 - 1e-4 * k, 1e-9);
    EXPECT_NEAR(f.alt_m, 213.98 + k, 1e-9);
    EXPECT_EQ(f.alt_ref, AltitudeReference::kMeanSeaLevel);
    EXPECT_NEAR(*f.rel_alt_m, 20.0 + k, 1e-9);
    ASSERT_TRUE(f.t_v_ns.has_value());
    EXPECT_NEAR(static_cast<double>(*f.t_v_ns), kStartsMs[k] * 1e6, 1e6) << "block " << k + 1;
    EXPECT_EQ(f.t_g_ns, UtcToUnixNs(2020, 4, 2, 15, 19, 50.0 + k) + 720764000);
  }
  EXPECT_EQ(log.report.records_skipped, 1);
  ASSERT_EQ(log.report.issues.size(), 1u);
  EXPECT_EQ(log.report.issues[0].ToString(),
            video + ":4: subtitle 4 at 1.200000000 s: no GPS coordinates");

  // The same fixes as the .SRT file beside it, which carries the same text.
  const GpsLog file_log = ReadGpsLog(dir + "/DJI_0001.SRT", GpsReaderOptions());
  ASSERT_EQ(file_log.fixes.size(), log.fixes.size());
  for (size_t i = 0; i < log.fixes.size(); ++i) {
    EXPECT_EQ(file_log.fixes[i].t_g_ns, log.fixes[i].t_g_ns);
    EXPECT_NEAR(static_cast<double>(*file_log.fixes[i].t_v_ns), static_cast<double>(*log.fixes[i].t_v_ns), 1e6);
  }
}

// A GPS5 payload: 4 samples over 1 s from GPSU 2023-06-15 10:30:<second>.000.
Bytes Gps5Payload(int second, int first_sample) {
  std::vector<int64_t> gps5;
  for (int k = first_sample; k < first_sample + 4; ++k) {
    gps5.insert(gps5.end(), {473976541 + 100 * k, 85443210 - 50 * k, 512345 + 1000 * k, 4500, 470});
  }
  char gpsu[20];
  std::snprintf(gpsu, sizeof(gpsu), "2306151030%02d.000", second);
  return Nest("DEVC", {Int32s("DVID", 'L', {1}, 1),
                       Nest("STRM", {Int32s("GPSF", 'L', {3}, 1),
                                     Klv("GPSU", 'U', 16, 1, Bytes(gpsu, gpsu + 16)), Uint16("GPSP", 120),
                                     Int32s("SCAL", 'l', {10000000, 10000000, 1000, 1000, 100}, 1),
                                     Int32s("GPS5", 'l', gps5, 5)})});
}

// Copies the video stream of `video` into a MOV/MP4 beside a `gpmd` data track holding
// `payloads`, one per second (what a GoPro writes).
void WriteWithGpmdTrack(const std::string& video, const std::vector<Bytes>& payloads,
                        const std::string& out) {
  AVFormatContext* in = nullptr;
  ASSERT_EQ(avformat_open_input(&in, video.c_str(), nullptr, nullptr), 0);
  ASSERT_GE(avformat_find_stream_info(in, nullptr), 0);
  AVFormatContext* o = nullptr;
  ASSERT_GE(avformat_alloc_output_context2(&o, nullptr, "mov", out.c_str()), 0);
  AVStream* vs = avformat_new_stream(o, nullptr);
  ASSERT_GE(avcodec_parameters_copy(vs->codecpar, in->streams[0]->codecpar), 0);
  vs->codecpar->codec_tag = 0;
  vs->time_base = in->streams[0]->time_base;
  AVStream* ds = avformat_new_stream(o, nullptr);
  ds->codecpar->codec_type = AVMEDIA_TYPE_DATA;
  ds->codecpar->codec_tag = MKTAG('g', 'p', 'm', 'd');
  ds->time_base = AVRational{1, 1000};
  ASSERT_GE(avio_open(&o->pb, out.c_str(), AVIO_FLAG_WRITE), 0);
  ASSERT_GE(avformat_write_header(o, nullptr), 0);
  AVPacket* pkt = av_packet_alloc();
  for (size_t i = 0; i < payloads.size(); ++i) {
    ASSERT_EQ(av_new_packet(pkt, static_cast<int>(payloads[i].size())), 0);
    std::memcpy(pkt->data, payloads[i].data(), payloads[i].size());
    pkt->pts = pkt->dts = av_rescale_q(static_cast<int64_t>(1000 * i), AVRational{1, 1000}, ds->time_base);
    pkt->duration = av_rescale_q(1000, AVRational{1, 1000}, ds->time_base);
    pkt->stream_index = 1;
    ASSERT_GE(av_interleaved_write_frame(o, pkt), 0);
  }
  while (av_read_frame(in, pkt) >= 0) {
    if (pkt->stream_index == 0) {
      av_packet_rescale_ts(pkt, in->streams[0]->time_base, vs->time_base);
      pkt->pos = -1;
      ASSERT_GE(av_interleaved_write_frame(o, pkt), 0);
    }
    av_packet_unref(pkt);
  }
  av_packet_free(&pkt);
  ASSERT_GE(av_write_trailer(o), 0);
  avio_closep(&o->pb);
  avformat_free_context(o);
  avformat_close_input(&in);
}

TEST(VideoTelemetry, GoProGpmdTrackThroughReadGpsLog) {
  const std::string dir = MakeTempDir("telemetry");
  const std::string plain = WritePlainVideo(dir + "/plain.mp4");
  EXPECT_EQ(DetectGpsLogFormat(plain), std::nullopt);  // a video without telemetry is no log
  const std::string video = dir + "/GX010001.MP4";
  WriteWithGpmdTrack(plain, {Gps5Payload(0, 0), Gps5Payload(1, 4)}, video);
  ASSERT_EQ(DetectGpsLogFormat(video), GpsLogFormat::kGpmf);
  const GpsLog log = ReadGpsLog(video, GpsReaderOptions());
  EXPECT_EQ(log.format, "gpmf");
  EXPECT_TRUE(log.report.issues.empty()) << log.report.BriefReport();
  ASSERT_EQ(log.fixes.size(), 8u);
  for (int k = 0; k < 8; ++k) {
    const GpsFix& f = log.fixes[static_cast<size_t>(k)];
    EXPECT_NEAR(f.lat_deg, 47.3976541 + 1e-5 * k, 1e-9);
    EXPECT_NEAR(f.lon_deg, 8.5443210 - 5e-6 * k, 1e-9);
    EXPECT_NEAR(f.alt_m, 512.345 + k, 1e-9);
    EXPECT_EQ(f.t_g_ns, UtcToUnixNs(2023, 6, 15, 10, 30, 0.0) + int64_t{250000000} * k);
    ASSERT_TRUE(f.t_v_ns.has_value());
    EXPECT_NEAR(static_cast<double>(*f.t_v_ns), 0.25e9 * k, 1e6) << k;
  }
}

// The ffmpeg program itself can mux a gpmd track, into MOV only (its "mp4" muxer refuses
// the tag) and one payload per input file (the raw data demuxer cuts packets at 1 KiB):
// `ffmpeg -i video.mp4 -f data -i payload.bin -map 0:v -map 1 -c copy -tag:d gpmd x.MOV`.
TEST(VideoTelemetry, GpmdTrackMuxedByTheFfmpegProgram) {
  if (!HaveFfmpeg()) GTEST_SKIP() << "the ffmpeg program is absent (scripts/install-deps.sh installs it)";
  const std::string dir = MakeTempDir("telemetry");
  const std::string plain = WritePlainVideo(dir + "/plain.mp4");
  const Bytes payload = Gps5Payload(7, 0);
  ASSERT_LT(payload.size(), 1024u);
  WriteFile(dir + "/gpmf.bin", std::string(payload.begin(), payload.end()));
  const std::string video = dir + "/GOPR0001.MOV";
  const std::string cmd = "ffmpeg -nostdin -v error -y -i " + plain + " -f data -i " + dir +
                          "/gpmf.bin -map 0:v -map 1:0 -c copy -tag:d:0 gpmd " + video;
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  ASSERT_EQ(DetectGpsLogFormat(video), GpsLogFormat::kGpmf);
  const GpsLog log = ReadGpsLog(video, GpsReaderOptions());
  EXPECT_TRUE(log.report.issues.empty()) << log.report.BriefReport();
  ASSERT_EQ(log.fixes.size(), 4u);
  for (int k = 0; k < 4; ++k) {
    const GpsFix& f = log.fixes[static_cast<size_t>(k)];
    EXPECT_NEAR(f.lat_deg, 47.3976541 + 1e-5 * k, 1e-9);
    EXPECT_EQ(f.t_g_ns, UtcToUnixNs(2023, 6, 15, 10, 30, 7.0) + int64_t{250000000} * k);
    // One payload without a duration: its samples are spread over GoPro's 1 s.
    EXPECT_EQ(*f.t_v_ns, int64_t{250000000} * k);
  }
}

TEST(VideoTelemetry, BrokenGpmdPayloadIsReportedWithItsFileOffset) {
  const std::string dir = MakeTempDir("telemetry");
  const std::string plain = WritePlainVideo(dir + "/plain.mp4");
  Bytes cut = Gps5Payload(1, 4);
  cut.resize(cut.size() - 20);
  const std::string video = dir + "/GX010002.MP4";
  WriteWithGpmdTrack(plain, {Gps5Payload(0, 0), cut}, video);
  const GpsLog log = ReadGpsLog(video, GpsReaderOptions());
  EXPECT_EQ(log.fixes.size(), 4u);  // the good payload
  bool found = false;
  for (const InputIssue& issue : log.report.issues) {
    if (issue.message.find("GPMF GPS5: size 20 x 4 = 80 bytes runs past its container") == std::string::npos) continue;
    found = true;
    EXPECT_GT(issue.where.byte_offset, 0);  // in the file: the packet's position + offset
    EXPECT_EQ(issue.ToString().rfind(video + " (byte " + std::to_string(issue.where.byte_offset) + "): ", 0), 0u)
        << issue.ToString();
  }
  EXPECT_TRUE(found) << log.report.BriefReport();
  EXPECT_GE(log.report.records_skipped, 1);
}

TEST(VideoTelemetry, VideoWithoutTelemetryOrNotAVideo) {
  const std::string dir = MakeTempDir("telemetry");
  const std::string plain = WritePlainVideo(dir + "/plain.mp4");
  EXPECT_EQ(ProbeVideoTelemetry(plain).kind, VideoTelemetryKind::kNone);
  EXPECT_EQ(ProbeVideoTelemetry(WriteFile(dir + "/x.mp4", "not a video")).kind, VideoTelemetryKind::kNone);
  try {
    ReadVideoTelemetry(plain, GpsReaderOptions());
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(plain + ": no telemetry track", 0), 0u) << e.what();
  }
}

TEST(VideoTelemetry, AssText) {
  EXPECT_EQ(AssDialogueToText("0,0,Default,,0,0,0,,{\\fs36}FrameCnt: 1\\N[latitude: 1.5], x"),
            "FrameCnt: 1\n[latitude: 1.5], x");
  EXPECT_EQ(AssDialogueToText("plain"), "plain");
}

// The same telemetry as a SubRip track in Matroska (what `ffmpeg -i DJI.MP4 -c copy x.mkv`
// makes of a DJI file): another subtitle codec, the same fixes.
TEST(VideoTelemetry, SubripTrackInMatroska) {
  if (!HaveFfmpeg()) GTEST_SKIP() << "the ffmpeg program is absent (scripts/install-deps.sh installs it)";
  const std::string dir = MakeTempDir("telemetry");
  std::string srt;
  for (int k = 0; k < 5; ++k) srt += DjiBlock(k + 1, kStartsMs[k], DjiBody(k));
  WriteFile(dir + "/t.srt", srt);
  const std::string video = dir + "/flight.mkv";
  const std::string cmd = "ffmpeg -nostdin -v error -y -f lavfi -i color=c=gray:s=64x48:r=10:d=2 -i " +
                          dir + "/t.srt -map 0:v -map 1:s -c:v mpeg4 -c:s srt " + video;
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const VideoTelemetry t = ReadVideoTelemetry(video, GpsReaderOptions());
  EXPECT_EQ(t.probe.codec, "subrip");
  EXPECT_EQ(t.log.format, "srt-track");
  ASSERT_EQ(t.log.fixes.size(), 5u);
  EXPECT_TRUE(t.log.report.issues.empty()) << t.log.report.BriefReport();
  for (int k = 0; k < 5; ++k) {
    EXPECT_EQ(t.log.fixes[static_cast<size_t>(k)].t_g_ns,
              UtcToUnixNs(2020, 4, 2, 15, 19, 50.0 + k) + 720764000);
    EXPECT_EQ(*t.log.fixes[static_cast<size_t>(k)].t_v_ns, int64_t{1000000} * kStartsMs[k]);
  }
}

// Every real DJI .SRT of the shared data muxed as a mov_text track of an MP4 (as DJI
// cameras write it): the track gives the same fixes as the file, the same records skipped,
// and each problem names the video and the subtitle (its number in the .SRT). Files ffmpeg
// itself refuses to mux (empty ones, the layout without subtitle times) are listed.
TEST(VideoTelemetry, RealDjiSrtFilesAsTracks) {
  ORTHOFUSE_REQUIRE_DATA(data);
  if (!HaveFfmpeg()) GTEST_SKIP() << "the ffmpeg program is absent (scripts/install-deps.sh installs it)";
  const std::string dir = MakeTempDir("telemetry");
  const std::string tiny = WritePlainVideo(dir + "/tiny.mp4");
  std::vector<std::string> files;
  for (const auto& e : std::filesystem::directory_iterator(data + "/dji-srt")) {
    if (e.path().extension() == ".SRT") files.push_back(e.path().string());
  }
  std::sort(files.begin(), files.end());
  ASSERT_GE(files.size(), 14u);
  std::vector<std::string> refused;
  const std::regex block_re("block ([0-9]+): (.*)");
  const std::regex dup_re("duplicate timestamp ([0-9.]+) \\(same time as (line|subtitle) ([0-9]+)\\), dropped");
  for (const std::string& srt : files) {
    const std::string stem = std::filesystem::path(srt).stem().string();
    const std::string video = dir + "/" + stem + ".MP4";
    const std::string cmd = "ffmpeg -nostdin -v quiet -y -i " + tiny + " -i " + srt +
                            " -map 0:v -map 1:s -c:v copy -c:s mov_text " + video;
    if (std::system(cmd.c_str()) != 0) {
      refused.push_back(stem);
      continue;
    }
    SCOPED_TRACE(srt);
    std::optional<GpsLog> file_log, track_log;
    std::string file_error, track_error;
    try {
      file_log = ReadGpsLog(srt, GpsReaderOptions());
    } catch (const InputError& e) {
      file_error = e.what();
    }
    try {
      track_log = ReadGpsLog(video, GpsReaderOptions());
    } catch (const InputError& e) {
      track_error = e.what();
    }
    ASSERT_EQ(file_log.has_value(), track_log.has_value()) << file_error << " | " << track_error;
    if (!file_log) {
      // The same refusal, naming the video instead of the .SRT and the subtitle.
      EXPECT_EQ(track_error.rfind(video + ": ", 0), 0u) << track_error;
      EXPECT_NE(track_error.find("none usable; first: line 1: subtitle 1 at 0.000000000 s: "),
                std::string::npos) << track_error;
      continue;
    }
    EXPECT_EQ(track_log->format, "srt-track");
    ASSERT_EQ(track_log->fixes.size(), file_log->fixes.size());
    EXPECT_EQ(track_log->report.records_skipped, file_log->report.records_skipped);
    for (size_t i = 0; i < file_log->fixes.size(); ++i) {
      const GpsFix& a = file_log->fixes[i];
      const GpsFix& b = track_log->fixes[i];
      ASSERT_EQ(a.t_g_ns, b.t_g_ns) << "fix " << i;
      ASSERT_EQ(a.lat_deg, b.lat_deg) << "fix " << i;
      ASSERT_EQ(a.lon_deg, b.lon_deg) << "fix " << i;
      ASSERT_TRUE(std::isnan(a.alt_m) ? std::isnan(b.alt_m) : a.alt_m == b.alt_m) << "fix " << i;
      if (a.t_v_ns) {
        ASSERT_TRUE(b.t_v_ns.has_value());
        ASSERT_NEAR(static_cast<double>(*a.t_v_ns), static_cast<double>(*b.t_v_ns), 1e6) << "fix " << i;
      }
    }
    // Each problem of the file is the same problem of the track, at the same subtitle.
    ASSERT_EQ(track_log->report.issues.size(), file_log->report.issues.size());
    for (size_t i = 0; i < file_log->report.issues.size(); ++i) {
      const InputIssue& fi = file_log->report.issues[i];
      const InputIssue& ti = track_log->report.issues[i];
      std::smatch m;
      if (fi.where.line == 0) {  // about the whole file (which clock it is on)
        EXPECT_EQ(ti.message, fi.message);
        EXPECT_EQ(ti.where.line, 0);
        continue;
      }
      if (!std::regex_match(fi.message, m, block_re)) {
        // A dropped duplicate time: the same time, the earlier record named by its subtitle.
        std::smatch fd, td;
        ASSERT_TRUE(std::regex_match(fi.message, fd, dup_re)) << fi.message;
        ASSERT_TRUE(std::regex_match(ti.message, td, dup_re)) << ti.message;
        EXPECT_EQ(fd[1].str(), td[1].str());
        EXPECT_EQ(fd[2].str(), "line");
        EXPECT_EQ(td[2].str(), "subtitle");
        EXPECT_LT(std::stoll(td[3].str()), ti.where.line);
        continue;
      }
      EXPECT_EQ(ti.where.file, video);
      EXPECT_EQ(std::to_string(ti.where.line), m[1].str()) << ti.ToString();
      EXPECT_EQ(ti.ToString().rfind(video + ":" + m[1].str() + ": subtitle " + m[1].str() + " at ", 0), 0u)
          << ti.ToString();
      EXPECT_EQ(ti.message.substr(ti.message.find(" s: ") + 4), m[2].str()) << ti.ToString();
    }
  }
  EXPECT_EQ(refused, (std::vector<std::string>{"broken_empty", "broken_empty2", "mavic_2_style"}));
}

}  // namespace
}  // namespace orthofuse
