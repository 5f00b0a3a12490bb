#include "core/base/io_error.h"

#include <cstring>

namespace orthofuse {
namespace {

std::string Message(const std::string& path, const std::string& what, int error_number) {
  std::string s = path + ": " + what;
  if (error_number != 0) s += std::string(": ") + std::strerror(error_number);
  return s;
}

}  // namespace

IoError::IoError(const std::string& path, const std::string& what, int error_number)
    : std::runtime_error(Message(path, what, error_number)), path_(path), error_number_(error_number) {}

}  // namespace orthofuse
