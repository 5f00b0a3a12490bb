#pragma once

// Buffers of collapsed tiles (CV_8UC4, 256 px square on the tile grid), recycled.

#include <cstddef>

#include <opencv2/core.hpp>

namespace orthofuse {

// A fresh size x size CV_8UC4 image (contents undefined) for a collapsed tile. Its buffer
// does not go back to the heap when the last copy of the Mat is released: it is kept (up
// to 64 MiB of them, process-wide) for the next call. Collapsed tiles are handed to
// writers, listeners and other threads, and come and go by the hundred per keyframe; from
// the heap each one was a fresh 256 KiB mapping, i.e. 64 page faults (docs/benchmarks.md
// "Blender"). Thread-safe.
cv::Mat NewCollapsedTile(int size);
// Bytes of the buffers NewCollapsedTile() keeps for reuse right now (the budget counts them).
size_t KeptCollapsedTileBytes();

}  // namespace orthofuse
