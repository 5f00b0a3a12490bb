#pragma once

#include <memory>
#include <string>

#include "core/sources/frame_source.h"
#include "core/sources/frame_source_options.h"
#include "core/sources/image_metadata.h"
#include "core/base/time.h"

namespace orthofuse {

// Parses an EXIF date-time ("2016:06:23 16:31:59"; '-' also accepted between the date
// fields) and an optional SubSecTime ("123" = 0.123 s; empty or non-digits: none) into
// nanoseconds, taking the civil time as if it were UTC: EXIF DateTimeOriginal carries no
// time zone, so the result is the camera's wall clock, a consistent video clock for one
// flight but offset from true UTC by the camera's zone (t_vg absorbs it). False when the
// text is not a valid date-time (e.g. the blank "    :  :     :  :  ").
bool ParseExifDateTime(const std::string& date_time, const std::string& sub_sec,
                       TimestampNs* t_ns);

// The capture time of a photo from Exif.Photo.DateTimeOriginal + SubSecTimeOriginal, as
// ParseExifDateTime. No fallback to Exif.Image.DateTime: editing software rewrites it.
// False when the photo has no valid DateTimeOriginal.
bool ReadPhotoTime(const ImageMetadata& metadata, TimestampNs* t_v_ns);

// Opens a folder of JPEG photos (.jpg / .jpeg, any case; not recursive) as kind
// "photo-folder", ordered by capture time (ties by file name), t_v = ReadPhotoTime. Opening
// reads every photo's metadata (headers only, no decoding); a photo whose metadata cannot
// be read or that has no capture time is skipped and reported by its file name (file order
// is not used as a fallback: mixing it with EXIF times would misorder the flight). The frame
// size is the first photo's header's. Throws InputError naming the folder when no photo is
// usable.
std::unique_ptr<FrameSource> OpenPhotoFolder(const std::string& folder,
                                             const FrameSourceOptions& options);

}  // namespace orthofuse
