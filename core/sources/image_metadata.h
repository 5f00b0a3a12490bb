#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

namespace orthofuse {

// One EXIF/XMP tag: its text as exiv2 prints it, and its numeric components where the tag
// is numeric (a GPS latitude "31/1 25/1 4776/100" gives {31, 25, 47.76}).
struct MetadataValue {
  std::string text;
  std::vector<double> numbers;
};

// Every EXIF and XMP tag of one image, read through exiv2, keyed by exiv2's full key
// ("Exif.Photo.DateTimeOriginal", "Xmp.drone-dji.RelativeAltitude"). Thread-safe to read
// different files from different threads (exiv2 is, once XMP is initialised; see .cc).
//
//   ImageMetadata md = ReadImageMetadata("DJI_0018.JPG");
//   if (auto v = md.Text("Exif.Photo.DateTimeOriginal")) ...
struct ImageMetadata {
  std::string file;
  int width_px = 0;   // pixel size from the image header (0 if exiv2 cannot tell)
  int height_px = 0;
  std::map<std::string, MetadataValue> tags;

  const MetadataValue* Find(const std::string& key) const;
  std::optional<std::string> Text(const std::string& key) const;
  // The tag's text parsed as one number (XMP values are text: "+40.20").
  std::optional<double> Number(const std::string& key) const;
};

// Reads all EXIF and XMP metadata of an image file. Throws InputError naming the file when
// it cannot be opened or is not an image exiv2 knows.
ImageMetadata ReadImageMetadata(const std::string& path);

}  // namespace orthofuse
