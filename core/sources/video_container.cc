#include "core/sources/video_container.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/display.h>
#include <libavutil/error.h>
}

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <memory>

#include "core/base/median.h"

namespace orthofuse {
namespace {

struct FormatCloser {
  void operator()(AVFormatContext* c) const { avformat_close_input(&c); }
};
using FormatPtr = std::unique_ptr<AVFormatContext, FormatCloser>;

std::string AvError(int code) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {0};
  av_strerror(code, buf, sizeof(buf));
  return buf;
}

double Q2d(AVRational q) { return q.den != 0 && q.num > 0 ? av_q2d(q) : 0.0; }

FormatPtr Open(const std::string& path) {
  AVFormatContext* raw = nullptr;
  const int rc = avformat_open_input(&raw, path.c_str(), nullptr, nullptr);
  if (rc < 0) throw InputError(path, "cannot open as a video container: " + AvError(rc));
  FormatPtr ctx(raw);
  if (const int rc2 = avformat_find_stream_info(ctx.get(), nullptr); rc2 < 0) {
    throw InputError(path, "cannot read the container's streams: " + AvError(rc2));
  }
  return ctx;
}

int VideoStream(const AVFormatContext* ctx) {
  for (unsigned i = 0; i < ctx->nb_streams; ++i) {
    const AVStream* st = ctx->streams[i];
    if (st->codecpar->codec_type == AVMEDIA_TYPE_VIDEO &&
        (st->disposition & AV_DISPOSITION_ATTACHED_PIC) == 0) {
      return static_cast<int>(i);
    }
  }
  return -1;
}

const char* FieldOrderName(AVFieldOrder f) {
  switch (f) {
    case AV_FIELD_PROGRESSIVE: return "progressive";
    case AV_FIELD_TT: return "tt";
    case AV_FIELD_BB: return "bb";
    case AV_FIELD_TB: return "tb";
    case AV_FIELD_BT: return "bt";
    default: return "";
  }
}

// Clockwise display rotation in 0, 90, 180, 270 (what ffmpeg's own players apply).
int Rotation(const AVStream* st) {
  size_t size = 0;
  const uint8_t* m = av_stream_get_side_data(st, AV_PKT_DATA_DISPLAYMATRIX, &size);
  if (m == nullptr || size < 9 * sizeof(int32_t)) return 0;
  const double ccw = av_display_rotation_get(reinterpret_cast<const int32_t*>(m));
  if (!std::isfinite(ccw)) return 0;
  int cw = static_cast<int>(std::lround(-ccw)) % 360;
  if (cw < 0) cw += 360;
  return (cw + 45) / 90 % 4 * 90;  // to the nearest quarter turn
}

VideoContainerInfo Describe(const std::string& path, const AVFormatContext* ctx) {
  VideoContainerInfo info;
  info.path = path;
  info.format = ctx->iformat != nullptr && ctx->iformat->name != nullptr ? ctx->iformat->name : "";
  info.has_timestamps = ctx->iformat == nullptr || (ctx->iformat->flags & AVFMT_NOTIMESTAMPS) == 0;
  const AVDictionaryEntry* created = av_dict_get(ctx->metadata, "creation_time", nullptr, 0);
  if (created != nullptr && created->value != nullptr) {
    info.creation_time_text = created->value;
    TimestampNs t = 0;
    if (ParseIsoDateTime(info.creation_time_text, &t)) info.creation_time_ns = t;
  }
  for (unsigned i = 0; i < ctx->nb_streams; ++i) {
    const AVMediaType type = ctx->streams[i]->codecpar->codec_type;
    if (type == AVMEDIA_TYPE_SUBTITLE) ++info.subtitle_streams;
    if (type == AVMEDIA_TYPE_DATA) ++info.data_streams;
  }
  info.video_stream = VideoStream(ctx);
  if (info.video_stream < 0) throw InputError(path, "the container has no video stream");
  const AVStream* st = ctx->streams[info.video_stream];
  const AVCodecParameters* par = st->codecpar;
  info.codec = avcodec_get_name(par->codec_id);
  info.width_px = par->width;
  info.height_px = par->height;
  info.start_time_s = st->start_time == AV_NOPTS_VALUE ? 0.0 : st->start_time * av_q2d(st->time_base);
  if (st->duration != AV_NOPTS_VALUE && st->duration > 0) {
    info.duration_s = st->duration * av_q2d(st->time_base);
  } else if (ctx->duration != AV_NOPTS_VALUE && ctx->duration > 0) {
    info.duration_s = static_cast<double>(ctx->duration) / AV_TIME_BASE;
  }
  info.avg_fps = Q2d(st->avg_frame_rate);
  info.r_fps = Q2d(st->r_frame_rate);
  info.frame_count = st->nb_frames > 0 ? st->nb_frames : -1;
  info.rotation_deg = Rotation(st);
  info.field_order = FieldOrderName(par->field_order);
  return info;
}

bool TakeDigits(const std::string& s, size_t* i, size_t n, int* v) {
  if (*i + n > s.size()) return false;
  *v = 0;
  for (size_t k = 0; k < n; ++k) {
    const char c = s[*i + k];
    if (!std::isdigit(static_cast<unsigned char>(c))) return false;
    *v = *v * 10 + (c - '0');
  }
  *i += n;
  return true;
}

std::string Ms(double s) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.3f ms", s * 1e3);
  return buf;
}

}  // namespace

bool VideoContainerInfo::interlaced() const {
  return field_order == "tt" || field_order == "bb" || field_order == "tb" || field_order == "bt";
}

std::string VideoContainerInfo::BriefReport() const {
  char buf[160];
  std::snprintf(buf, sizeof(buf), "%s %dx%d, start %.3f s, %.3f fps (base %.3f)", codec.c_str(),
                width_px, height_px, start_time_s, avg_fps, r_fps);
  std::string text = format + ", " + buf;
  text += creation_time_text.empty() ? ", no creation_time" : ", created " + creation_time_text;
  if (rotation_deg != 0) text += ", rotated " + std::to_string(rotation_deg);
  if (interlaced()) text += ", interlaced (" + field_order + ")";
  return text;
}

VideoContainerInfo ProbeVideoContainer(const std::string& path) {
  const FormatPtr ctx = Open(path);
  return Describe(path, ctx.get());
}

std::vector<std::string> VideoFrameTimes::Notes() const {
  std::vector<std::string> notes;
  if (variable_rate) {
    notes.push_back("variable frame rate: frame intervals " + Ms(min_interval_s) + " .. " +
                    Ms(max_interval_s) + " (median " + Ms(median_interval_s) +
                    "); frames are timed by their own PTS");
  }
  if (backward_steps > 0) {
    notes.push_back(std::to_string(backward_steps) + " frame(s) whose PTS is not after the "
                    "previous frame's (first: frame " + std::to_string(first_backward) +
                    "); they are timed after the previous frame and later frames keep their steps");
  }
  if (last_is_zero) notes.push_back("the last frame's PTS is 0; it is timed one interval after the previous frame");
  if (without_pts > 0) notes.push_back(std::to_string(without_pts) + " packet(s) without PTS or DTS");
  return notes;
}

VideoFrameTimes ReadVideoFrameTimes(const std::string& path) {
  FormatPtr ctx = Open(path);
  const VideoContainerInfo info = Describe(path, ctx.get());
  const int index = info.video_stream;
  AVStream* st = ctx->streams[index];
  for (unsigned i = 0; i < ctx->nb_streams; ++i) {
    ctx->streams[i]->discard = static_cast<int>(i) == index ? AVDISCARD_DEFAULT : AVDISCARD_ALL;
  }
  const double tb = av_q2d(st->time_base);
  const int64_t start = st->start_time == AV_NOPTS_VALUE ? 0 : st->start_time;
  // Packets in decode order: (decode key, pts). Decode order is presentation order within a
  // run of increasing DTS up to the B-frame reordering, which sorting each run undoes; a DTS
  // that goes back (a restart, concatenated recordings) starts a new run.
  struct Packet {
    int64_t key, pts;
  };
  std::vector<Packet> packets;
  VideoFrameTimes times;
  AVPacket* pkt = av_packet_alloc();
  if (pkt == nullptr) throw InputError(path, "out of memory");
  for (;;) {
    const int rc = av_read_frame(ctx.get(), pkt);
    if (rc < 0) break;  // EOF, or a damaged tail: the frames up to it are what there is
    if (pkt->stream_index == index) {
      const int64_t pts = pkt->pts != AV_NOPTS_VALUE ? pkt->pts : pkt->dts;
      if (pts == AV_NOPTS_VALUE) {
        ++times.without_pts;
      } else {
        packets.push_back({pkt->dts != AV_NOPTS_VALUE ? pkt->dts : pts, pts});
      }
    }
    av_packet_unref(pkt);
  }
  av_packet_free(&pkt);
  if (packets.size() > 1 && packets.back().pts == 0 && packets[packets.size() - 2].pts > 0) {
    times.last_is_zero = true;
  }
  const size_t sorted_end = times.last_is_zero ? packets.size() - 1 : packets.size();
  for (size_t begin = 0; begin < sorted_end;) {
    size_t end = begin + 1;
    while (end < sorted_end && packets[end].key >= packets[end - 1].key) ++end;
    std::stable_sort(packets.begin() + static_cast<std::ptrdiff_t>(begin),
                     packets.begin() + static_cast<std::ptrdiff_t>(end),
                     [](const Packet& a, const Packet& b) { return a.pts < b.pts; });
    begin = end;
  }
  for (const Packet& p : packets) times.t_v_ns.push_back(SecondsToNs((p.pts - start) * tb));
  std::vector<double> steps;
  for (size_t i = 1; i < times.t_v_ns.size(); ++i) {
    if (times.last_is_zero && i + 1 == times.t_v_ns.size()) break;
    const TimestampNs d = times.t_v_ns[i] - times.t_v_ns[i - 1];
    if (d > 0) {
      steps.push_back(NsToSeconds(d));
    } else {
      if (times.backward_steps == 0) times.first_backward = static_cast<int64_t>(i);
      ++times.backward_steps;
    }
  }
  if (!steps.empty()) {
    times.median_interval_s = Median(steps);
    times.min_interval_s = *std::min_element(steps.begin(), steps.end());
    times.max_interval_s = *std::max_element(steps.begin(), steps.end());
    int64_t off = 0;
    for (const double s : steps) {
      if (std::abs(s - times.median_interval_s) > 0.1 * times.median_interval_s) ++off;
    }
    times.variable_rate = off * 20 > static_cast<int64_t>(steps.size());
  }
  return times;
}

FrameClock::FrameClock(double fps) {
  if (std::isfinite(fps) && fps > 0.0 && fps <= 1000.0) {
    fps_ = fps;
    fps_assumed_ = false;
  }
}

TimestampNs FrameClock::Stamp(int64_t index, double pts_ms) {
  constexpr double kMaxPlausibleMs = 1e12;  // ~31 years: beyond is a bogus timestamp
  const bool finite = std::isfinite(pts_ms) && pts_ms >= 0.0 && pts_ms < kMaxPlausibleMs;
  const TimestampNs raw = finite ? std::llround(pts_ms * 1e6) : 0;
  const DurationNs step = std::llround(1e9 / fps_);
  const TimestampNs after_anchor =
      anchor_t_ns_ + std::llround(static_cast<double>(index - anchor_index_) * 1e9 / fps_);
  TimestampNs t = 0;
  bool bad = false;
  if (index == 0) {
    offset_ = 0;
    t = raw;  // a bad first PTS: the clock starts at 0
    bad = !finite;
  } else if (!finite) {
    t = after_anchor;
    bad = true;
  } else {
    if (may_revert_ && raw + revert_offset_ > last_t_ns_ &&
        raw + revert_offset_ <= last_t_ns_ + 10 * step) {
      offset_ = revert_offset_;
    }
    may_revert_ = false;
    t = raw + offset_;
    if (t <= last_t_ns_) {
      revert_offset_ = offset_;
      may_revert_ = true;
      t = after_anchor;
      offset_ = t - raw;
      bad = true;
      ++rebases_;
    } else if (!fps_assumed_ && std::llabs((t - last_t_ns_) - step) * 10 > step) {
      ++irregular_steps_;
    }
  }
  if (bad) {
    if (bad_frames_ == 0) {
      first_bad_index_ = index;
      first_bad_pts_ms_ = pts_ms;
    }
    ++bad_frames_;
  }
  if (!bad || index == 0) {
    anchor_index_ = index;
    anchor_t_ns_ = t;
  }
  last_t_ns_ = t;
  return t;
}

bool ParseIsoDateTime(const std::string& text, TimestampNs* t_ns) {
  int y = 0, mo = 0, d = 0, h = 0, mi = 0, sec = 0;
  size_t i = 0;
  auto sep = [&](const char* accepted) {
    if (i >= text.size() || std::string(accepted).find(text[i]) == std::string::npos) return false;
    ++i;
    return true;
  };
  if (!TakeDigits(text, &i, 4, &y) || !sep("-") || !TakeDigits(text, &i, 2, &mo) || !sep("-") ||
      !TakeDigits(text, &i, 2, &d) || !sep("T ") || !TakeDigits(text, &i, 2, &h) || !sep(":") ||
      !TakeDigits(text, &i, 2, &mi) || !sep(":") || !TakeDigits(text, &i, 2, &sec)) {
    return false;
  }
  if (y < 1970 || y > 2200 || mo < 1 || mo > 12 || d < 1 || d > 31 || h > 23 || mi > 59 ||
      sec > 60) {
    return false;
  }
  int64_t frac_ns = 0;
  if (i < text.size() && text[i] == '.') {
    int64_t scale = 100000000;
    size_t digits = 0;
    for (++i; i < text.size() && std::isdigit(static_cast<unsigned char>(text[i])); ++i, ++digits) {
      frac_ns += (text[i] - '0') * scale;
      scale /= 10;
    }
    if (digits == 0) return false;
  }
  int64_t offset_s = 0;
  if (i < text.size() && text[i] == 'Z') {
    ++i;
  } else if (i < text.size() && (text[i] == '+' || text[i] == '-')) {
    const int sign = text[i] == '-' ? -1 : 1;
    ++i;
    int oh = 0, om = 0;
    if (!TakeDigits(text, &i, 2, &oh)) return false;
    if (i < text.size() && text[i] == ':') ++i;
    if (!TakeDigits(text, &i, 2, &om) || oh > 14 || om > 59) return false;
    offset_s = sign * (oh * 3600 + om * 60);
  }
  if (i != text.size()) return false;
  *t_ns = UtcToUnixNs(y, mo, d, h, mi, 0.0) + (int64_t{sec} - offset_s) * kNsPerSecond + frac_ns;
  return true;
}

}  // namespace orthofuse
