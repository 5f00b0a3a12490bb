#pragma once

// The exit status of the `orthofuse` command line, the same for every subcommand (README,
// "Exit codes"). Issue 18; the lead's issue 17 names the same values.
namespace orthofuse {

constexpr int kExitOk = 0;
constexpr int kExitInternalError = 1;    // a bug: any exception other than the ones below
constexpr int kExitBadInput = 2;         // InputError (core/base/input_error.h): fix the input
constexpr int kExitIoError = 3;          // IoError (core/base/io_error.h): disk full, unwritable, locked
constexpr int kExitNoGeoreference = 4;   // the run finished but could not georeference the map
constexpr int kExitNoMosaic = 5;         // georeferenced, but no keyframe went into the mosaic
constexpr int kExitInterrupted = 130;    // SIGINT / SIGTERM (core/base/interrupt.h); 128 + SIGINT

}  // namespace orthofuse
