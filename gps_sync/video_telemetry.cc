#include "gps_sync/video_telemetry.h"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/error.h>
}

#include <glog/logging.h>

#include <cctype>
#include <cstdio>
#include <memory>
#include <vector>

#include "gps_sync/gpmf_reader.h"
#include "gps_sync/srt_reader.h"

namespace orthofuse {
namespace {

struct FormatCloser {
  void operator()(AVFormatContext* c) const { avformat_close_input(&c); }
};
struct CodecCloser {
  void operator()(AVCodecContext* c) const { avcodec_free_context(&c); }
};
struct PacketFreer {
  void operator()(AVPacket* p) const { av_packet_free(&p); }
};
using FormatPtr = std::unique_ptr<AVFormatContext, FormatCloser>;
using CodecPtr = std::unique_ptr<AVCodecContext, CodecCloser>;
using PacketPtr = std::unique_ptr<AVPacket, PacketFreer>;

std::string AvError(int code) {
  char buf[AV_ERROR_MAX_STRING_SIZE] = {0};
  av_strerror(code, buf, sizeof(buf));
  return buf;
}

FormatPtr OpenContainer(const std::string& path, std::string* why) {
  AVFormatContext* raw = nullptr;
  const int rc = avformat_open_input(&raw, path.c_str(), nullptr, nullptr);
  if (rc < 0) {
    *why = "cannot open as a video container: " + AvError(rc);
    return nullptr;
  }
  return FormatPtr(raw);
}

bool IsTextSubtitle(AVCodecID id) {
  return id == AV_CODEC_ID_MOV_TEXT || id == AV_CODEC_ID_SUBRIP || id == AV_CODEC_ID_TEXT ||
         id == AV_CODEC_ID_ASS || id == AV_CODEC_ID_SSA || id == AV_CODEC_ID_WEBVTT;
}

VideoTelemetryProbe ProbeOpened(const AVFormatContext* ctx) {
  VideoTelemetryProbe probe;
  const AVDictionaryEntry* created = av_dict_get(ctx->metadata, "creation_time", nullptr, 0);
  if (created != nullptr && created->value != nullptr) {
    probe.creation_time_text = created->value;
    TimestampNs t = 0;
    if (ParseIsoDateTime(probe.creation_time_text, &t)) probe.creation_time_ns = t;
  }
  for (unsigned i = 0; i < ctx->nb_streams; ++i) {
    const AVCodecParameters* par = ctx->streams[i]->codecpar;
    if (par->codec_tag == MKTAG('g', 'p', 'm', 'd')) {
      probe.kind = VideoTelemetryKind::kGpmf;
      probe.stream_index = static_cast<int>(i);
      probe.codec = "gpmd";
      return probe;
    }
    if (par->codec_type == AVMEDIA_TYPE_SUBTITLE && IsTextSubtitle(par->codec_id) &&
        probe.kind == VideoTelemetryKind::kNone) {
      probe.kind = VideoTelemetryKind::kSubtitle;
      probe.stream_index = static_cast<int>(i);
      probe.codec = avcodec_get_name(par->codec_id);
    }
  }
  return probe;
}

// The video stream's start, the origin of the video clock (as OpenCV's CAP_PROP_POS_MSEC).
double VideoStartSeconds(const AVFormatContext* ctx) {
  for (unsigned i = 0; i < ctx->nb_streams; ++i) {
    const AVStream* st = ctx->streams[i];
    if (st->codecpar->codec_type == AVMEDIA_TYPE_VIDEO &&
        (st->disposition & AV_DISPOSITION_ATTACHED_PIC) == 0) {
      return st->start_time == AV_NOPTS_VALUE ? 0.0 : st->start_time * av_q2d(st->time_base);
    }
  }
  return 0.0;
}

// A packet's presentation time on the video clock, ns.
TimestampNs PacketTime(const AVPacket* pkt, const AVStream* st, double video_start_s) {
  const int64_t ts = pkt->pts != AV_NOPTS_VALUE ? pkt->pts : pkt->dts;
  if (ts == AV_NOPTS_VALUE) return 0;
  return SecondsToNs(static_cast<double>(ts) * av_q2d(st->time_base) - video_start_s);
}

// Reads every packet of stream `index`, handing each to `take`.
template <typename Take>
void ForEachPacket(AVFormatContext* ctx, int index, const std::string& path, Take take) {
  for (unsigned i = 0; i < ctx->nb_streams; ++i) {
    ctx->streams[i]->discard = static_cast<int>(i) == index ? AVDISCARD_DEFAULT : AVDISCARD_ALL;
  }
  PacketPtr pkt(av_packet_alloc());
  if (!pkt) throw InputError(path, "out of memory");
  for (;;) {
    const int rc = av_read_frame(ctx, pkt.get());
    if (rc == AVERROR_EOF) break;
    if (rc < 0) {
      LOG(WARNING) << path << ": reading stopped early: " << AvError(rc);
      break;
    }
    if (pkt->stream_index == index) take(pkt.get());
    av_packet_unref(pkt.get());
  }
}

GpsLog ReadGpmfTrack(AVFormatContext* ctx, int index, const std::string& path,
                     const GpsReaderOptions& options) {
  const AVStream* st = ctx->streams[index];
  const double start_s = VideoStartSeconds(ctx);
  std::vector<GpmfPayload> payloads;
  ForEachPacket(ctx, index, path, [&](const AVPacket* pkt) {
    GpmfPayload p;
    p.bytes.assign(pkt->data, pkt->data + pkt->size);
    p.t_v_ns = PacketTime(pkt, st, start_s);
    p.duration_ns = pkt->duration > 0 ? SecondsToNs(pkt->duration * av_q2d(st->time_base)) : 0;
    p.file_offset = pkt->pos;
    payloads.push_back(std::move(p));
  });
  if (payloads.empty()) throw InputError(path, "the gpmd track has no payload");
  return ReadGpmfPayloads(payloads, path, options);
}

// The text of one decoded subtitle (all its rectangles).
std::string SubtitleText(const AVSubtitle& sub) {
  std::string text;
  for (unsigned r = 0; r < sub.num_rects; ++r) {
    const AVSubtitleRect* rect = sub.rects[r];
    if (!text.empty()) text += '\n';
    if (rect->type == SUBTITLE_ASS && rect->ass != nullptr) {
      text += AssDialogueToText(rect->ass);
    } else if (rect->type == SUBTITLE_TEXT && rect->text != nullptr) {
      text += rect->text;
    }
  }
  return text;
}

GpsLog ReadSubtitleTrack(AVFormatContext* ctx, int index, const std::string& path,
                         const GpsReaderOptions& options) {
  AVStream* st = ctx->streams[index];
  const AVCodec* codec = avcodec_find_decoder(st->codecpar->codec_id);
  if (codec == nullptr) throw InputError(path, "no decoder for the subtitle track");
  CodecPtr dec(avcodec_alloc_context3(codec));
  if (!dec || avcodec_parameters_to_context(dec.get(), st->codecpar) < 0) {
    throw InputError(path, "cannot set up the subtitle decoder");
  }
  dec->pkt_timebase = st->time_base;
  if (const int rc = avcodec_open2(dec.get(), codec, nullptr); rc < 0) {
    throw InputError(path, "cannot open the subtitle decoder: " + AvError(rc));
  }
  const double start_s = VideoStartSeconds(ctx);
  std::vector<SrtCue> cues;
  ForEachPacket(ctx, index, path, [&](AVPacket* pkt) {
    SrtCue cue;
    cue.record = static_cast<int64_t>(cues.size()) + 1;
    cue.t_v_ns = PacketTime(pkt, st, start_s);
    AVSubtitle sub;
    int got = 0;
    const int rc = avcodec_decode_subtitle2(dec.get(), &sub, &got, pkt);
    if (rc < 0) {
      cue.error = "cannot decode the subtitle packet: " + AvError(rc);
    } else if (got) {
      cue.text = SubtitleText(sub);
      avsubtitle_free(&sub);
    }
    // An empty subtitle is how MP4 muxers fill the gaps between cues: not a cue. Cues are
    // numbered without them, so record k is the k-th subtitle of the .SRT it came from.
    if (cue.error.empty() && cue.text.find_first_not_of(" \t\r\n") == std::string::npos) return;
    cues.push_back(std::move(cue));
  });
  return ReadSrtCues(cues, path, options);
}

}  // namespace

std::string AssDialogueToText(const std::string& ass) {
  size_t i = 0;
  const int fields = ass.rfind("Dialogue:", 0) == 0 ? 9 : 8;
  for (int commas = 0; commas < fields; ++i) {
    if (i >= ass.size()) return ass;  // not in ASS form: the text as it is
    if (ass[i] == ',') ++commas;
  }
  std::string out;
  for (; i < ass.size(); ++i) {
    if (ass[i] == '{') {
      const size_t close = ass.find('}', i);
      if (close != std::string::npos) {
        i = close;
        continue;
      }
    }
    if (ass[i] == '\\' && i + 1 < ass.size() && (ass[i + 1] == 'N' || ass[i + 1] == 'n')) {
      out += '\n';
      ++i;
    } else if (ass[i] == '\\' && i + 1 < ass.size() && ass[i + 1] == 'h') {
      out += ' ';
      ++i;
    } else {
      out += ass[i];
    }
  }
  return out;
}

VideoTelemetryProbe ProbeVideoTelemetry(const std::string& path) {
  std::string why;
  const FormatPtr ctx = OpenContainer(path, &why);
  if (!ctx) return VideoTelemetryProbe();
  return ProbeOpened(ctx.get());
}

VideoTelemetry ReadVideoTelemetry(const std::string& path, const GpsReaderOptions& options) {
  std::string why;
  FormatPtr ctx = OpenContainer(path, &why);
  if (!ctx) throw InputError(path, why);
  // Stream start times as OpenCV sees them (it runs the same probe before decoding).
  if (const int rc = avformat_find_stream_info(ctx.get(), nullptr); rc < 0) {
    throw InputError(path, "cannot read the container's streams: " + AvError(rc));
  }
  VideoTelemetry t;
  t.probe = ProbeOpened(ctx.get());
  switch (t.probe.kind) {
    case VideoTelemetryKind::kGpmf:
      t.log = ReadGpmfTrack(ctx.get(), t.probe.stream_index, path, options);
      break;
    case VideoTelemetryKind::kSubtitle:
      t.log = ReadSubtitleTrack(ctx.get(), t.probe.stream_index, path, options);
      break;
    case VideoTelemetryKind::kNone:
      throw InputError(path, "no telemetry track (neither a GoPro gpmd data track nor a text "
                             "subtitle track): this video carries no GPS; its GPS log must "
                             "come from a separate file");
  }
  LOG(INFO) << path << ": " << t.probe.codec << " telemetry track, " << t.log.fixes.size()
            << " fixes" << (t.probe.creation_time_text.empty()
                                ? ""
                                : ", creation_time " + t.probe.creation_time_text);
  return t;
}

}  // namespace orthofuse
