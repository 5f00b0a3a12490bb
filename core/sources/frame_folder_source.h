#pragma once

#include <memory>
#include <string>
#include <vector>

#include "core/sources/frame_source.h"
#include "core/sources/frame_source_options.h"
#include "core/base/input_error.h"
#include "core/base/time.h"

namespace orthofuse {

// One image file of a list-based source, known before it is decoded.
struct ImageEntry {
  std::string path;        // the image file
  TimestampNs t_v_ns = 0;  // video clock
  InputLocation where;     // where it was listed (frames.csv:12), or the file itself
};

// A FrameSource over image files with known times (frame folder, photo folder, NPU dataset):
// decodes one file per Next() with cv::imread (colour, EXIF orientation ignored so the pixels
// stay in sensor order, matching the camera model). An image that cannot be decoded, or
// whose size differs from the source's, is skipped and reported at its `where`.
// Not thread-safe; use from one thread.
class ImageListSource : public FrameSource {
 public:
  // `entries` in non-decreasing time order. `info` gives kind and path (and the frame size,
  // when the caller knows it); count, first/last time and mean rate are filled here, and an
  // unknown frame size from the first entry's header. `report` carries what listing found.
  ImageListSource(FrameSourceInfo info, std::vector<ImageEntry> entries, InputReport report,
                  const FrameSourceOptions& options);

  const FrameSourceInfo& Info() const override { return info_; }
  bool Next(Frame* frame) override;
  const InputReport& Report() const override { return report_; }

 private:
  cv::Mat Decode(const ImageEntry& entry);  // empty when skipped (and reported)

  FrameSourceInfo info_;
  std::vector<ImageEntry> entries_;
  InputReport report_;
  FrameSelector selector_;
  size_t next_ = 0;  // entries_[next_] is the next to consider
  bool reversed_ = false;  // options.reverse: entries_ run backwards (indices stay the source's)
};

// Reads the image size from a file's header without decoding it (exiv2); false when the
// header cannot be read.
bool ReadImageSize(const std::string& path, int* width_px, int* height_px);

// Parses frames.csv: a header naming the columns `file` and `time` (any order, other columns
// ignored), then one frame per line: file relative to the csv's folder, time in decimal
// seconds on the video clock (exact). Lines with a missing column, a bad number, a time not
// after the previous good line's, or a file that does not exist are skipped into *report
// with their line number; blank lines and lines starting with '#' are ignored. Throws
// InputError naming the file when it cannot be read, the header is wrong, or no line is usable.
std::vector<ImageEntry> ReadFramesCsv(const std::string& csv_path, InputReport* report);

// Opens a frame folder: `path` is the frames.csv file or the folder that holds it (kind
// "frame-folder"). Throws InputError as ReadFramesCsv does.
std::unique_ptr<FrameSource> OpenFrameFolder(const std::string& path,
                                             const FrameSourceOptions& options);

}  // namespace orthofuse
