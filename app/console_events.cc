#include "app/console_events.h"

#include <unistd.h>

#include <cmath>
#include <cstdarg>
#include <type_traits>

namespace orthofuse {
namespace {

std::string Format(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
std::string Format(const char* fmt, ...) {
  char buffer[1024];
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(buffer, sizeof(buffer), fmt, args);
  va_end(args);
  return buffer;
}

std::string Bar(const ProgressEvent& e) {
  constexpr int kWidth = 30;
  if (e.total_frames <= 0) return "";
  const int filled = static_cast<int>(kWidth * std::min<double>(1.0, static_cast<double>(e.frames) / e.total_frames));
  return "[" + std::string(filled, '#') + std::string(kWidth - filled, '.') + "] ";
}

}  // namespace

ConsoleEvents::ConsoleEvents(std::string prefix, std::FILE* out)
    : prefix_(std::move(prefix)), out_(out), tty_(isatty(fileno(out)) != 0) {}

void ConsoleEvents::Line(const std::string& text) {
  if (bar_shown_) std::fputs("\n", out_);
  bar_shown_ = false;
  std::fprintf(out_, "%s: %s\n", prefix_.c_str(), text.c_str());
  std::fflush(out_);
}

void ConsoleEvents::operator()(const PipelineEvent& event) {
  std::visit(
      [this](const auto& e) {
        using T = std::decay_t<decltype(e)>;
        if constexpr (std::is_same_v<T, ProgressEvent>) {
          if (e.final) return;
          const std::string total = e.total_frames > 0 ? "/" + std::to_string(e.total_frames) : "";
          const std::string text = Format("frame %lld%s, %lld keyframes, %.1f frames/s", static_cast<long long>(e.frames),
                                          total.c_str(), static_cast<long long>(e.keyframes), e.frames_per_s);
          if (tty_) {
            std::fprintf(out_, "\r%s: %s%s\033[K", prefix_.c_str(), Bar(e).c_str(), text.c_str());
            std::fflush(out_);
            bar_shown_ = true;
          } else {
            Line(text);
          }
        } else if constexpr (std::is_same_v<T, TrackingEvent>) {
          Line(Format("frame %lld: %s", static_cast<long long>(e.frame_index), e.state.c_str()));
        } else if constexpr (std::is_same_v<T, MosaicStartedEvent>) {
          Line(Format("georeferenced after %lld keyframes; mosaic level %d (%.3f m/px), EPSG:%d",
                      static_cast<long long>(e.keyframes_waiting), e.level, e.gsd_m, e.epsg));
        } else if constexpr (std::is_same_v<T, MosaicProgressEvent>) {
          Line(Format("%lld keyframes blended, %lld tiles; t_vg %.3f s (sigma %.3f s%s), residual %.2f m",
                      static_cast<long long>(e.blended), static_cast<long long>(e.tiles), e.t_vg_s, e.t_vg_sigma_s,
                      e.observable ? "" : ", not observable", e.residual_rms_m));
        } else if constexpr (std::is_same_v<T, MilestoneEvent>) {
          Line(e.text);
        } else if constexpr (std::is_same_v<T, WarningEvent>) {
          Line("warning: " + e.text);
        }
        // Georeference, footprint, tile and timing events: in the summary and the session files.
      },
      event);
}

}  // namespace orthofuse
