// TimeSync::ExplainNoGeoreference: why no georeference was published, in words for the user
// (issue 19 part 2).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <string>

#include "gps_sync/time_sync.h"

namespace orthofuse {
namespace {

// "1 h 02 min 05.3 s", "12.5 s" (sign kept).
std::string HumanDuration(double s) {
  char buf[96];
  const char* sign = s < 0 ? "-" : "";
  s = std::abs(s);
  if (s < 60.0) {
    std::snprintf(buf, sizeof(buf), "%s%.1f s", sign, s);
  } else if (s < 3600.0) {
    std::snprintf(buf, sizeof(buf), "%s%d min %04.1f s", sign, static_cast<int>(s / 60), std::fmod(s, 60.0));
  } else if (s < 86400.0 * 3) {
    std::snprintf(buf, sizeof(buf), "%s%d h %02d min %02.0f s", sign, static_cast<int>(s / 3600),
                  static_cast<int>(std::fmod(s, 3600.0) / 60), std::floor(std::fmod(s, 60.0)));
  } else {
    std::snprintf(buf, sizeof(buf), "%s%.1f days", sign, s / 86400.0);
  }
  return buf;
}

// A clock reading: seconds, and the UTC date and time when it looks like Unix time.
std::string ClockReading(TimestampNs ns) {
  const double s = NsToSeconds(ns);
  char num[48];
  std::snprintf(num, sizeof(num), "%.3f s", s);
  std::string out = num;
  if (s > 3.15e8 && s < 4.1e9) {  // 1980 .. 2100
    const std::time_t t = static_cast<std::time_t>(std::floor(s));
    std::tm tm{};
    gmtime_r(&t, &tm);
    char buf[48];
    std::strftime(buf, sizeof(buf), " (%Y-%m-%d %H:%M:%S UTC)", &tm);
    out += buf;
  }
  return out;
}

}  // namespace

std::string TimeSync::ExplainNoGeoreference() const {
  if (published_.valid) return "";
  std::string why = history_.empty() ? "no estimate yet" : history_.back().status;
  if (why.empty()) why = "no estimate passed the gates";
  if (keyframes_.empty()) return why + "; the SLAM sent no keyframes";
  TimestampNs v0 = keyframes_.begin()->second.t_v_ns, v1 = v0;
  for (const auto& [id, kf] : keyframes_) {
    v0 = std::min(v0, kf.t_v_ns);
    v1 = std::max(v1, kf.t_v_ns);
  }
  if (track_.samples().empty()) return why + "; the GPS log has no usable fix";
  const TimestampNs g0 = track_.samples().front().t_g_ns, g1 = track_.samples().back().t_g_ns;
  std::string s = why + ". Video clock: keyframes from " + ClockReading(v0) + " to " + ClockReading(v1) + " (" +
                  HumanDuration(NsToSeconds(v1 - v0)) + "); GPS clock: fixes from " + ClockReading(g0) + " to " +
                  ClockReading(g1) + " (" + HumanDuration(NsToSeconds(g1 - g0)) + "). ";
  // t_vg = t_g - t_v: the offsets at which the video overlaps the log at all.
  const double lo = NsToSeconds(g0 - v1), hi = NsToSeconds(g1 - v0);
  char buf[400];
  std::snprintf(buf, sizeof(buf),
                "The GPS clock's start reads %s more than the video clock's; the video overlaps the log "
                "for t_vg in [%.3f, %.3f] s",
                HumanDuration(NsToSeconds(g0 - v0)).c_str(), lo, hi);
  s += buf;
  if (searched_) {
    const double slo = NsToSeconds(searched_lo_ns_), shi = NsToSeconds(searched_hi_ns_);
    std::snprintf(buf, sizeof(buf), ", and t_vg in [%.3f, %.3f] s was searched", slo, shi);
    s += buf;
    if (shi < lo || slo > hi) {
      std::snprintf(buf, sizeof(buf), " (%s away from any overlap)",
                    HumanDuration(shi < lo ? lo - shi : slo - hi).c_str());
      s += buf;
    }
  }
  s += ". ";
  if (options_.known_t_vg_s) {
    s += "t_vg is given as known (known_t_vg_s): check that the photos' times are on the GPS clock.";
  } else if (options_.t_vg_hint_s) {
    s += "Widen the hint's window (--t-vg-window S, sync.t_vg_window_s) or drop --t-vg-hint to search every "
         "offset.";
  } else if (options_.WindowSearch()) {
    s += "Search every offset (sync.coarse: auto, without sync.search_center_s), widen "
         "sync.search_window_s, or give --t-vg-hint S [--t-vg-window S].";
  } else if (why.find("ambiguous") != std::string::npos || why.find("not observable") != std::string::npos) {
    s += "Every such offset was searched, and the track's shape does not single one out (see above): give "
         "--t-vg-hint S [--t-vg-window S] or sync.prior_t_vg_s (e.g. the video's creation time).";
  } else {
    s += "Every such offset was searched: the track's shape matches at none (a log of another flight, or too "
         "little motion so far?); if the clocks are known, give --t-vg-hint S [--t-vg-window S].";
  }
  return s;
}

}  // namespace orthofuse
