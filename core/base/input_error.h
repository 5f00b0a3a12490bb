#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace orthofuse {

// Where in an input something was wrong. line is 1-based (0: not line-based, e.g. a binary
// file, where byte_offset may be set instead; -1: unknown).
struct InputLocation {
  std::string file;
  int64_t line = 0;
  int64_t byte_offset = -1;

  // "path/to/file:12" or "path/to/file (byte 4096)" or "path/to/file".
  std::string ToString() const;
};

// Thrown at a boundary (config, input file, argument) when the input cannot be used at all.
// The message always names the file, and the line or key where there is one; the CLI turns
// it into one line and a non-zero exit.
class InputError : public std::runtime_error {
 public:
  InputError(const InputLocation& where, const std::string& what);
  InputError(const std::string& file, const std::string& what);

  const InputLocation& where() const { return where_; }

 private:
  InputLocation where_;
};

// One recovered problem: a malformed record that was skipped while the rest of the file was
// usable. Readers collect these instead of throwing.
struct InputIssue {
  InputLocation where;
  std::string message;

  std::string ToString() const;  // "file:12: message"
};

// What a reader did with a file: how many records it used and which ones it skipped, why.
struct InputReport {
  std::string file;
  int64_t records_used = 0;
  int64_t records_skipped = 0;
  std::vector<InputIssue> issues;  // at most kMaxIssues kept; records_skipped counts all

  static constexpr size_t kMaxIssues = 1000;

  // Records a skipped record at `line` of `file`.
  void Skip(int64_t line, const std::string& message);
  // Records a problem that did not skip a record (e.g. a missing optional field).
  void Warn(int64_t line, const std::string& message);
  // "file: 120 records used, 3 skipped (first: line 7: bad checksum)".
  std::string BriefReport() const;
};

}  // namespace orthofuse
