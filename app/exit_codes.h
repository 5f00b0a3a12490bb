#pragma once

namespace orthofuse {

// The process exit codes of `orthofuse` (README "Exit codes"); every command uses them.
enum ExitCode : int {
  kExitOk = 0,
  kExitInternal = 1,         // a failure that is not the input's fault (a bug, an unexpected error)
  kExitBadInput = 2,         // bad input: a file, line, key or option, named in the message
  kExitIo = 3,               // I/O or resource failure: disk full, permission, out of memory
  kExitNoGeoreference = 4,   // the map could not be georeferenced (the SLAM result is still written)
  kExitNoMosaic = 5,         // georeferenced, but no keyframe could be blended into the mosaic
  kExitInterrupted = 130,    // stopped by SIGINT or SIGTERM
};

}  // namespace orthofuse
