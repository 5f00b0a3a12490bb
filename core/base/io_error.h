#pragma once

#include <stdexcept>
#include <string>

#include "core/base/exit_codes.h"

namespace orthofuse {

// Thrown when the machine, not the input, fails: a file of the session cannot be created,
// written, flushed, synced, closed or renamed (disk full, read-only or vanished folder), or
// the session folder is locked by another process. The message names the file and the
// errno text: "out/tiles/L1/3_4.tif: write failed: No space left on device".
//
// Distinct from InputError (core/base/input_error.h, bad input the user can fix in the input):
// the CLI maps IoError to kExitIoError (3; core/base/exit_codes.h), and a failed write never
// ends in exit 0. Thread-safe (an immutable value).
class IoError : public std::runtime_error {
 public:
  // `error_number`: the errno of the failed call, 0 when there is none (e.g. GDAL reported
  // the failure); its strerror text is appended to the message.
  IoError(const std::string& path, const std::string& what, int error_number = 0);

  const std::string& path() const { return path_; }
  int error_number() const { return error_number_; }

 private:
  std::string path_;
  int error_number_;
};

}  // namespace orthofuse
