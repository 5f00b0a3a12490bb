#include "gps_sync/nmea_reader.h"

#include <vector>

#include "gps_sync/gps_reader_util.h"

namespace orthofuse {
namespace {

constexpr TimestampNs kDayNs = 86400 * kNsPerSecond;

struct Gst {
  TimestampNs tod_ns = 0;
  double hacc_m = 0.0;
  double vacc_m = 0.0;
};

// A GGA fix before its date is known, and the RMC dates seen so far (in file order).
struct Pending {
  GpsFix fix;        // t_g_ns holds the time of day for now
  size_t rmc_before;  // number of dated RMCs seen before this GGA
};
struct RmcDate {
  TimestampNs tod_ns;
  TimestampNs day_start_ns;
};

struct ParseState {
  std::vector<Pending> ggas;
  std::vector<RmcDate> rmcs;
  // A GST that came before its GGA (a plain flag, not std::optional: GCC 12 warns
  // -Wmaybe-uninitialized on the optional's payload here).
  bool has_pending_gst = false;
  Gst pending_gst;
};

void AttachGst(const Gst& gst, GpsFix* fix) {
  fix->hacc_m = gst.hacc_m;
  fix->vacc_m = gst.vacc_m;
}

// Uses one decoded sentence in `state`.
void UseSentence(const NmeaSentence& s, int64_t line_no, ParseState* state) {
  if (s.type == NmeaType::kGga) {
    Pending p{s.fix, state->rmcs.size()};
    p.fix.source_line = line_no;
    if (state->has_pending_gst && state->pending_gst.tod_ns == p.fix.t_g_ns) {
      AttachGst(state->pending_gst, &p.fix);
      state->has_pending_gst = false;
    }
    state->ggas.push_back(std::move(p));
  } else if (s.type == NmeaType::kRmc) {
    if (s.rmc_dated) state->rmcs.push_back(RmcDate{s.tod_ns, s.rmc_day_start_ns});
  } else if (s.type == NmeaType::kGst) {
    const Gst gst{s.tod_ns, s.gst_hacc_m, s.gst_vacc_m};
    GpsFix* last = state->ggas.empty() ? nullptr : &state->ggas.back().fix;
    if (last != nullptr && last->t_g_ns == gst.tod_ns && !last->hacc_m) {
      AttachGst(gst, last);
    } else {
      state->pending_gst = gst;
      state->has_pending_gst = true;
    }
  }
}

// Turns each GGA's time of day into ns since the epoch (see the header for the rules).
void AssignDates(ParseState* state, InputReport* report) {
  if (state->ggas.empty()) return;
  if (state->rmcs.empty()) {
    report->Warn(0, "no RMC sentence with a date: times are counted from 00:00 UTC of the "
                    "unknown first day (1970-01-01 stands for it)");
    TimestampNs day = 0, prev = -1;
    for (Pending& p : state->ggas) {
      if (prev >= 0 && p.fix.t_g_ns < prev - kDayNs / 2) day += kDayNs;
      prev = p.fix.t_g_ns;
      p.fix.t_g_ns += day;
    }
    return;
  }
  for (Pending& p : state->ggas) {
    const RmcDate& rmc = state->rmcs[p.rmc_before > 0 ? p.rmc_before - 1 : 0];
    p.fix.t_g_ns += NmeaDayOf(p.fix.t_g_ns, rmc.tod_ns, rmc.day_start_ns);
  }
}

}  // namespace

GpsLog ReadNmeaLog(const std::string& path, const GpsReaderOptions& options) {
  const std::vector<std::string> lines =
      gps_internal::SplitLines(gps_internal::ReadWholeFile(path));
  InputReport report;
  report.file = path;
  ParseState state;
  int64_t records = 0;
  for (size_t i = 0; i < lines.size(); ++i) {
    const int64_t line_no = static_cast<int64_t>(i) + 1;
    const std::string_view text = gps_internal::Trim(lines[i]);
    if (text.empty()) continue;
    ++records;
    std::string reason;
    NmeaSentence sentence;
    if (DecodeNmeaSentence(text, options.nmea_require_checksum, &sentence, &reason)) {
      UseSentence(sentence, line_no, &state);
    } else {
      report.Skip(line_no, reason);
    }
  }
  AssignDates(&state, &report);
  std::vector<GpsFix> fixes;
  for (Pending& p : state.ggas) {
    if (p.fix.hacc_m && *p.fix.hacc_m > options.max_hacc_m) {
      report.Skip(p.fix.source_line, "GST horizontal accuracy " +
                                         gps_internal::FormatNumber(*p.fix.hacc_m) +
                                         " m exceeds max_hacc_m " +
                                         gps_internal::FormatNumber(options.max_hacc_m));
      continue;
    }
    fixes.push_back(std::move(p.fix));
  }
  return gps_internal::FinishLog("nmea", std::move(fixes), std::move(report), records, "lines",
                                 records == 0 ? "empty file" : "no GGA sentence found");
}

}  // namespace orthofuse
