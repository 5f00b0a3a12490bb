#include "core/sources/image_metadata.h"

#include <exiv2/exiv2.hpp>

#include <cstdlib>
#include <mutex>

#include "core/base/input_error.h"

namespace orthofuse {
namespace {

// exiv2's XMP parser must be initialised once before use from several threads.
void InitXmpOnce() {
  static std::once_flag once;
  std::call_once(once, [] {
    Exiv2::XmpParser::initialize();
    Exiv2::LogMsg::setLevel(Exiv2::LogMsg::mute);  // its warnings go to stderr otherwise
  });
}

template <typename Datum>
MetadataValue ToValue(const Datum& datum) {
  MetadataValue v;
  v.text = datum.toString();
  const Exiv2::TypeId type = datum.typeId();
  const bool numeric = type == Exiv2::unsignedByte || type == Exiv2::unsignedShort ||
                       type == Exiv2::unsignedLong || type == Exiv2::unsignedRational ||
                       type == Exiv2::signedByte || type == Exiv2::signedShort ||
                       type == Exiv2::signedLong || type == Exiv2::signedRational ||
                       type == Exiv2::tiffFloat || type == Exiv2::tiffDouble;
  if (numeric) {
    for (long i = 0; i < datum.count(); ++i) v.numbers.push_back(datum.toFloat(i));
  }
  return v;
}

}  // namespace

const MetadataValue* ImageMetadata::Find(const std::string& key) const {
  const auto it = tags.find(key);
  return it == tags.end() ? nullptr : &it->second;
}

std::optional<std::string> ImageMetadata::Text(const std::string& key) const {
  const MetadataValue* v = Find(key);
  if (v == nullptr) return std::nullopt;
  return v->text;
}

std::optional<double> ImageMetadata::Number(const std::string& key) const {
  const MetadataValue* v = Find(key);
  if (v == nullptr) return std::nullopt;
  if (v->numbers.size() == 1) return v->numbers[0];
  char* end = nullptr;
  const double x = std::strtod(v->text.c_str(), &end);
  if (end == v->text.c_str()) return std::nullopt;
  return x;
}

ImageMetadata ReadImageMetadata(const std::string& path) {
  InitXmpOnce();
  ImageMetadata md;
  md.file = path;
  try {
    Exiv2::Image::AutoPtr image = Exiv2::ImageFactory::open(path);
    image->readMetadata();
    md.width_px = image->pixelWidth();
    md.height_px = image->pixelHeight();
    for (const auto& datum : image->exifData()) md.tags[datum.key()] = ToValue(datum);
    for (const auto& datum : image->xmpData()) md.tags[datum.key()] = ToValue(datum);
  } catch (const Exiv2::AnyError& e) {
    throw InputError(path, std::string("cannot read image metadata: ") + e.what());
  }
  return md;
}

}  // namespace orthofuse
