#pragma once

#include <cstdio>
#include <memory>
#include <string>

#include "app/pipeline/events.h"

namespace orthofuse {

// Prints the pipeline's events on the console as `prefix: ...` lines. On a terminal the
// frame progress is one line redrawn in place (a bar); into a pipe or a file it is one line
// per milestone (every progress event, georeference, mosaic start, warnings).
class ConsoleEvents {
 public:
  explicit ConsoleEvents(std::string prefix, std::FILE* out = stdout);
  void operator()(const PipelineEvent& event);

 private:
  void Line(const std::string& text);
  std::string prefix_;
  std::FILE* out_;
  bool tty_;
  bool bar_shown_ = false;  // a progress bar is on the current line
};

}  // namespace orthofuse
