#include "core/base/input_error.h"

namespace orthofuse {

std::string InputLocation::ToString() const {
  if (line > 0) return file + ":" + std::to_string(line);
  if (byte_offset >= 0) return file + " (byte " + std::to_string(byte_offset) + ")";
  return file;
}

InputError::InputError(const InputLocation& where, const std::string& what)
    : std::runtime_error(where.ToString() + ": " + what), where_(where) {}

InputError::InputError(const std::string& file, const std::string& what)
    : InputError(InputLocation{file, 0, -1}, what) {}

std::string InputIssue::ToString() const { return where.ToString() + ": " + message; }

void InputReport::Skip(int64_t line, const std::string& message) {
  ++records_skipped;
  Warn(line, message);
}

void InputReport::Warn(int64_t line, const std::string& message) {
  if (issues.size() >= kMaxIssues) return;
  InputIssue issue;
  issue.where.file = file;
  issue.where.line = line;
  issue.message = message;
  issues.push_back(std::move(issue));
}

std::string InputReport::BriefReport() const {
  std::string s = file + ": " + std::to_string(records_used) + " records used, " +
                  std::to_string(records_skipped) + " skipped";
  if (!issues.empty()) s += " (first: " + issues.front().ToString() + ")";
  return s;
}

}  // namespace orthofuse
