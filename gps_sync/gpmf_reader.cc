#include "gps_sync/gpmf_reader.h"

#include <glog/logging.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <optional>

#include "core/sources/frame_source.h"
#include "gps_sync/gps_reader_util.h"

namespace orthofuse {
namespace {

constexpr int kMaxDepth = 8;  // DEVC > STRM > ... ; GoPro nests 2 levels

constexpr uint32_t Key(const char (&s)[5]) {
  return (uint32_t{static_cast<uint8_t>(s[0])} << 24) | (uint32_t{static_cast<uint8_t>(s[1])} << 16) |
         (uint32_t{static_cast<uint8_t>(s[2])} << 8) | uint32_t{static_cast<uint8_t>(s[3])};
}

std::string KeyName(uint32_t key) {
  std::string s(4, '?');
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((key >> (24 - 8 * i)) & 0xff);
    s[static_cast<size_t>(i)] = std::isprint(static_cast<unsigned char>(c)) ? c : '?';
  }
  return s;
}

// One KLV: its header fields and where its value lies in the payload.
struct Klv {
  uint32_t key = 0;
  char type = 0;
  size_t struct_size = 0;
  size_t repeat = 0;
  size_t at = 0;          // offset of the header
  size_t value_at = 0;    // offset of the value
  size_t value_size = 0;  // struct_size x repeat (without padding)
  size_t next = 0;        // offset of the next KLV at this level
  size_t truncated_from = 0;  // containers cut short: the size the header claimed; else 0
};

// Bytes of one value of a GPMF type; 0 for containers / complex ('?'), -1 unknown.
int TypeSize(char t) {
  switch (t) {
    case 'b': case 'B': case 'c': return 1;
    case 's': case 'S': return 2;
    case 'l': case 'L': case 'f': case 'F': case 'q': return 4;
    case 'd': case 'j': case 'J': case 'Q': return 8;
    case 'G': case 'U': return 16;
    case '?': case 0: return 0;
    default: return -1;
  }
}

// Reads the KLV header at `at` of [at, end). False with *why when it does not fit there
// (then k->next is 0: nothing after it at this level can be trusted) or its type is unknown
// (k->next is set: the KLV can be stepped over).
bool ReadKlv(const std::vector<uint8_t>& b, size_t at, size_t end, Klv* k, std::string* why) {
  if (end - at < 8) {
    *why = "truncated KLV header (" + std::to_string(end - at) + " bytes left)";
    return false;
  }
  const uint8_t* p = b.data() + at;
  k->next = 0;
  k->key = (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) | (uint32_t{p[2]} << 8) | p[3];
  for (int i = 0; i < 4; ++i) {
    if (p[i] < 0x20 || p[i] > 0x7e) {
      *why = "not a GPMF key (non-ASCII FourCC)";
      return false;
    }
  }
  k->type = static_cast<char>(p[4]);
  k->struct_size = p[5];
  k->repeat = (size_t{p[6]} << 8) | p[7];
  k->at = at;
  k->value_at = at + 8;
  k->value_size = k->struct_size * k->repeat;
  k->truncated_from = 0;
  if (k->type == 0 && k->value_size > end - k->value_at) {
    k->truncated_from = k->value_size;  // a cut-off container: read what is there
    k->value_size = end - k->value_at;
  }
  if (k->value_size > end - k->value_at) {
    *why = KeyName(k->key) + ": size " + std::to_string(k->struct_size) + " x " +
           std::to_string(k->repeat) + " = " + std::to_string(k->value_size) +
           " bytes runs past its container (" + std::to_string(end - k->value_at) + " left)";
    return false;
  }
  const size_t padded = (k->value_size + 3) & ~size_t{3};
  k->next = k->value_at + std::min(padded, end - k->value_at);
  if (TypeSize(k->type) < 0) {
    char hex[8];
    std::snprintf(hex, sizeof(hex), "0x%02x", p[4]);
    *why = KeyName(k->key) + ": unknown type " + hex + ", KLV skipped";
    return false;  // k->next is set: the caller can step over it
  }
  return true;
}

uint64_t BigEndian(const uint8_t* p, int n) {
  uint64_t v = 0;
  for (int i = 0; i < n; ++i) v = (v << 8) | p[i];
  return v;
}

// One numeric value of type t at p (TypeSize(t) bytes available).
double ReadNumber(const uint8_t* p, char t) {
  switch (t) {
    case 'b': return static_cast<int8_t>(p[0]);
    case 'B': case 'c': return p[0];
    case 's': return static_cast<int16_t>(BigEndian(p, 2));
    case 'S': return static_cast<double>(BigEndian(p, 2));
    case 'l': return static_cast<int32_t>(BigEndian(p, 4));
    case 'L': case 'F': return static_cast<double>(BigEndian(p, 4));
    case 'q': return static_cast<int32_t>(BigEndian(p, 4)) / 65536.0;
    case 'j': return static_cast<double>(static_cast<int64_t>(BigEndian(p, 8)));
    case 'J': return static_cast<double>(BigEndian(p, 8));
    case 'Q': return static_cast<double>(static_cast<int64_t>(BigEndian(p, 8))) / 4294967296.0;
    case 'f': {
      const uint32_t u = static_cast<uint32_t>(BigEndian(p, 4));
      float f;
      std::memcpy(&f, &u, 4);
      return f;
    }
    case 'd': {
      const uint64_t u = BigEndian(p, 8);
      double d;
      std::memcpy(&d, &u, 8);
      return d;
    }
    default: return std::nan("");
  }
}

// "lllllllSS" or "f[8]L" → one type character per field; empty + *why when malformed.
std::string ExpandType(const std::string& type, std::string* why) {
  std::string out;
  for (size_t i = 0; i < type.size(); ++i) {
    if (type[i] == '[') {
      const size_t close = type.find(']', i);
      int64_t count = 0;
      if (out.empty() || close == std::string::npos ||
          !gps_internal::ParseUnsigned(type.substr(i + 1, close - i - 1), &count) || count < 1 ||
          count > 255) {
        *why = "TYPE '" + type + "': bad array count";
        return "";
      }
      out.append(static_cast<size_t>(count - 1), out.back());
      i = close;
    } else if (TypeSize(type[i]) <= 0) {
      *why = "TYPE '" + type + "': unknown field type '" + std::string(1, type[i]) + "'";
      return "";
    } else {
      out += type[i];
    }
  }
  return out;
}

// The numbers of every sample of a data KLV, each field divided by its SCAL. Fields come
// from TYPE for '?' structs, else struct_size / size of the type. False + *why on mismatch.
bool DecodeRows(const std::vector<uint8_t>& b, const Klv& k, const std::string& type,
                const std::vector<double>& scal, std::vector<std::vector<double>>* rows,
                std::string* why) {
  std::string fields;
  if (k.type == '?') {
    fields = ExpandType(type, why);
    if (fields.empty()) {
      if (why->empty()) *why = "complex struct without a TYPE";
      return false;
    }
  } else {
    const int size = TypeSize(k.type);
    if (size <= 0 || k.struct_size % static_cast<size_t>(size) != 0) {
      *why = "struct size " + std::to_string(k.struct_size) + " is not a multiple of type '" +
             std::string(1, k.type) + "'";
      return false;
    }
    fields.assign(k.struct_size / static_cast<size_t>(size), k.type);
  }
  size_t bytes = 0;
  for (const char t : fields) bytes += static_cast<size_t>(TypeSize(t));
  if (bytes != k.struct_size) {
    *why = "TYPE gives " + std::to_string(bytes) + " bytes per sample, struct size is " +
           std::to_string(k.struct_size);
    return false;
  }
  if (!scal.empty() && scal.size() != 1 && scal.size() < fields.size()) {
    *why = "SCAL has " + std::to_string(scal.size()) + " values for " +
           std::to_string(fields.size()) + " fields";
    return false;
  }
  for (size_t r = 0; r < k.repeat; ++r) {
    const uint8_t* p = b.data() + k.value_at + r * k.struct_size;
    std::vector<double> row;
    for (size_t f = 0; f < fields.size(); ++f) {
      const double s = scal.empty() ? 1.0 : scal.size() == 1 ? scal[0] : scal[f];
      row.push_back(s != 0.0 ? ReadNumber(p, fields[f]) / s : std::nan(""));
      p += TypeSize(fields[f]);
    }
    rows->push_back(std::move(row));
  }
  return true;
}

// GPSU "yymmddhhmmss.sss" (UTC, years 20yy).
bool ParseGpsu(const std::vector<uint8_t>& b, const Klv& k, TimestampNs* t_ns) {
  if (k.value_size < 16) return false;
  const std::string s(reinterpret_cast<const char*>(b.data() + k.value_at), 16);
  int v[6];
  for (int i = 0; i < 6; ++i) {
    if (!std::isdigit(static_cast<unsigned char>(s[2 * i])) ||
        !std::isdigit(static_cast<unsigned char>(s[2 * i + 1]))) {
      return false;
    }
    v[i] = (s[2 * i] - '0') * 10 + (s[2 * i + 1] - '0');
  }
  if (s[12] != '.' || !std::isdigit(static_cast<unsigned char>(s[13])) ||
      !std::isdigit(static_cast<unsigned char>(s[14])) ||
      !std::isdigit(static_cast<unsigned char>(s[15]))) {
    return false;
  }
  const int ms = (s[13] - '0') * 100 + (s[14] - '0') * 10 + (s[15] - '0');
  if (v[1] < 1 || v[1] > 12 || v[2] < 1 || v[2] > 31 || v[3] > 23 || v[4] > 59 || v[5] > 60) {
    return false;
  }
  *t_ns = UtcToUnixNs(2000 + v[0], v[1], v[2], v[3], v[4], 0.0) + v[5] * kNsPerSecond +
          int64_t{ms} * 1000000;
  return true;
}

// What one STRM holds, collected in order.
struct Stream {
  std::vector<double> scal;
  std::string type;
  std::optional<TimestampNs> gpsu_ns;
  std::optional<int> fix;
  std::optional<double> dop;
  std::string altitude_ref;               // GPSA ("MSLV": mean sea level); empty: WGS 84
  std::vector<std::vector<double>> rows;  // GPS5 or GPS9 samples
  uint32_t key = 0;                       // which of the two
  size_t data_at = 0;                     // offset of the (first) data KLV
};

class PayloadParser {
 public:
  PayloadParser(const GpmfPayload& payload, InputReport* report)
      : b_(payload.bytes), payload_(payload), report_(report) {}

  std::vector<GpmfGpsSample> Run() {
    Walk(0, b_.size(), 0);
    return std::move(samples_);
  }

 private:
  void Problem(size_t at, const std::string& message, bool skipped) {
    const int64_t offset = payload_.file_offset >= 0 ? payload_.file_offset + static_cast<int64_t>(at)
                                                     : static_cast<int64_t>(at);
    const InputLocation where{report_->file, 0, offset};
    const std::string text = "GPMF " + message;
    if (skipped) {
      ReportSkip(report_, where, text);
    } else {
      ReportWarn(report_, where, text);
    }
  }

  // Walks the KLVs of [begin, end); containers recurse, streams are collected.
  void Walk(size_t begin, size_t end, int depth) {
    for (size_t at = begin; at < end;) {
      Klv k;
      std::string why;
      if (!ReadKlv(b_, at, end, &k, &why)) {
        if (k.next > at) {
          Problem(at, why, true);
          at = k.next;
          continue;
        }
        Problem(at, why + "; rest of the container skipped", true);
        return;
      }
      if (k.truncated_from > 0) {
        Problem(at, KeyName(k.key) + ": container truncated, " + std::to_string(k.value_size) +
                        " of " + std::to_string(k.truncated_from) + " bytes present", false);
      }
      if (k.type == 0 && depth < kMaxDepth) {
        if (k.key == Key("STRM")) {
          ReadStream(k.value_at, k.value_at + k.value_size, depth + 1);
        } else {
          Walk(k.value_at, k.value_at + k.value_size, depth + 1);
        }
      }
      at = k.next;
    }
  }

  void ReadStream(size_t begin, size_t end, int depth) {
    Stream s;
    for (size_t at = begin; at < end;) {
      Klv k;
      std::string why;
      if (!ReadKlv(b_, at, end, &k, &why)) {
        if (k.next > at) {
          Problem(at, why, true);
          at = k.next;
          continue;
        }
        Problem(at, why + "; rest of the stream skipped", true);
        break;
      }
      at = k.next;
      ReadStreamKlv(k, depth, &s);
    }
    Emit(s);
  }

  void ReadStreamKlv(const Klv& k, int depth, Stream* s) {
    std::string why;
    if (k.type == 0) {
      if (depth < kMaxDepth) Walk(k.value_at, k.value_at + k.value_size, depth + 1);
    } else if (k.key == Key("SCAL") || k.key == Key("GPSF") || k.key == Key("GPSP")) {
      std::vector<std::vector<double>> rows;
      if (!DecodeRows(b_, k, "", {}, &rows, &why) || rows.empty() || rows[0].empty()) {
        Problem(k.at, KeyName(k.key) + ": " + (why.empty() ? "no value" : why) + ", ignored", false);
        return;
      }
      if (k.key == Key("SCAL")) {
        s->scal.clear();
        for (const auto& row : rows) s->scal.insert(s->scal.end(), row.begin(), row.end());
      } else if (k.key == Key("GPSF")) {
        s->fix = static_cast<int>(rows[0][0]);
      } else {
        s->dop = rows[0][0] / 100.0;
      }
    } else if (k.key == Key("TYPE")) {
      s->type.assign(reinterpret_cast<const char*>(b_.data() + k.value_at), k.value_size);
      s->type.erase(std::find(s->type.begin(), s->type.end(), '\0'), s->type.end());
    } else if (k.key == Key("GPSA")) {
      if (k.value_size >= 4) {
        s->altitude_ref.assign(reinterpret_cast<const char*>(b_.data() + k.value_at), 4);
      }
    } else if (k.key == Key("GPSU")) {
      TimestampNs t = 0;
      if (ParseGpsu(b_, k, &t)) {
        s->gpsu_ns = t;
      } else {
        Problem(k.at, "GPSU: not a \"yymmddhhmmss.sss\" UTC time", false);
      }
    } else if (k.key == Key("GPS5") || k.key == Key("GPS9")) {
      const size_t before = s->rows.size();
      const size_t min_fields = k.key == Key("GPS5") ? 3 : 9;
      if (!DecodeRows(b_, k, s->type, s->scal, &s->rows, &why) ||
          (k.repeat > 0 && s->rows.back().size() < min_fields)) {
        if (why.empty()) why = "fewer than " + std::to_string(min_fields) + " fields per sample";
        s->rows.resize(before);
        Problem(k.at, KeyName(k.key) + ": " + why + "; " + std::to_string(k.repeat) +
                          " samples skipped", true);
        report_->records_skipped += static_cast<int64_t>(k.repeat) - (k.repeat > 0 ? 1 : 0);
        return;
      }
      if (before == 0) s->data_at = k.at;
      s->key = k.key;
    }
  }

  // Turns a stream's GPS rows into timed samples.
  void Emit(const Stream& s) {
    if (s.rows.empty()) return;
    const size_t n = s.rows.size();
    const DurationNs duration = payload_.duration_ns > 0 ? payload_.duration_ns : kNsPerSecond;
    const bool gps9 = s.key == Key("GPS9");
    if (!gps9 && !s.gpsu_ns) {
      Problem(s.data_at, "GPS5 without a GPSU time in its stream; " + std::to_string(n) +
                             " samples skipped", true);
      report_->records_skipped += static_cast<int64_t>(n) - 1;
      return;
    }
    const TimestampNs epoch_2000 = UtcToUnixNs(2000, 1, 1, 0, 0, 0.0);
    for (size_t i = 0; i < n; ++i) {
      const std::vector<double>& r = s.rows[i];
      const DurationNs offset = static_cast<DurationNs>(static_cast<double>(duration) * i / n);
      GpmfGpsSample g;
      g.key = KeyName(s.key);
      g.altitude_msl = s.altitude_ref == "MSLV";
      g.byte_offset = static_cast<int64_t>(s.data_at);
      g.t_v_ns = payload_.t_v_ns + offset;
      g.lat_deg = r[0], g.lon_deg = r[1], g.alt_m = r[2];
      g.speed_2d_mps = r.size() > 3 ? r[3] : 0.0;
      g.speed_3d_mps = r.size() > 4 ? r[4] : 0.0;
      if (gps9) {
        if (!std::isfinite(r[5]) || !std::isfinite(r[6]) || r[5] < 0 || r[5] > 100000 ||
            r[6] < 0 || r[6] > 86401) {
          Problem(s.data_at, "GPS9 sample " + std::to_string(i) + ": bad date/time, skipped", true);
          continue;
        }
        g.t_g_ns = epoch_2000 + static_cast<int64_t>(r[5]) * 86400 * kNsPerSecond +
                   std::llround(r[6] * 1e9);
        g.dop = r[7];
        g.fix = static_cast<int>(r[8]);
      } else {
        g.t_g_ns = *s.gpsu_ns + offset;
        g.dop = s.dop.value_or(0.0);
        g.fix = s.fix.value_or(-1);
      }
      samples_.push_back(std::move(g));
    }
  }

  const std::vector<uint8_t>& b_;
  const GpmfPayload& payload_;
  InputReport* report_;
  std::vector<GpmfGpsSample> samples_;
};

// A sample as a fix, or false + *why to skip it.
bool SampleToFix(const GpmfGpsSample& s, GpsFix* fix, std::string* why) {
  if (s.fix >= 0 && s.fix < 2) {
    *why = "no GPS lock (fix " + std::to_string(s.fix) + ")";
    return false;
  }
  if (s.dop > kMaxGpmfDop) {
    *why = "DOP " + gps_internal::FormatNumber(s.dop) + " above " +
           gps_internal::FormatNumber(kMaxGpmfDop);
    return false;
  }
  if (!gps_internal::CheckLatLon(s.lat_deg, s.lon_deg, why)) return false;
  if (s.lat_deg == 0.0 && s.lon_deg == 0.0) {
    *why = "latitude and longitude are 0,0 (no GPS lock)";
    return false;
  }
  fix->t_g_ns = s.t_g_ns;
  fix->t_v_ns = s.t_v_ns;
  fix->lat_deg = s.lat_deg;
  fix->lon_deg = s.lon_deg;
  fix->alt_m = std::isfinite(s.alt_m) ? s.alt_m : std::nan("");
  fix->alt_ref = !std::isfinite(s.alt_m) ? AltitudeReference::kUnknown
                 : s.altitude_msl        ? AltitudeReference::kMeanSeaLevel
                                         : AltitudeReference::kEllipsoid;
  return true;
}

}  // namespace

std::vector<GpmfGpsSample> ParseGpmfGps(const GpmfPayload& payload, InputReport* report) {
  return PayloadParser(payload, report).Run();
}

GpsLog ReadGpmfPayloads(const std::vector<GpmfPayload>& payloads, const std::string& name,
                        const GpsReaderOptions& /*options*/) {
  InputReport report;
  report.file = name;
  std::vector<const GpmfPayload*> order;
  for (const GpmfPayload& p : payloads) order.push_back(&p);
  std::stable_sort(order.begin(), order.end(),
                   [](const GpmfPayload* a, const GpmfPayload* b) { return a->t_v_ns < b->t_v_ns; });
  std::vector<GpsFix> fixes;
  int64_t samples = 0;
  for (size_t i = 0; i < order.size(); ++i) {
    GpmfPayload timed = *order[i];
    if (timed.duration_ns <= 0 && i + 1 < order.size()) {
      timed.duration_ns = order[i + 1]->t_v_ns - timed.t_v_ns;
    }
    for (const GpmfGpsSample& s : ParseGpmfGps(timed, &report)) {
      ++samples;
      GpsFix fix;
      std::string why;
      const int64_t offset = timed.file_offset >= 0 ? timed.file_offset + s.byte_offset : s.byte_offset;
      if (!SampleToFix(s, &fix, &why)) {
        ReportSkip(&report, InputLocation{name, 0, offset}, s.key + " sample: " + why);
        continue;
      }
      fix.source_line = samples;
      fixes.push_back(std::move(fix));
    }
  }
  VLOG(1) << name << ": " << order.size() << " gpmd payloads, " << samples << " GPS samples";
  return gps_internal::FinishLog("gpmf", std::move(fixes), std::move(report), samples,
                                 "GPMF GPS samples", "no GPS5/GPS9 sample in the gpmd track");
}

}  // namespace orthofuse
