#pragma once

#include <string>
#include <vector>

namespace orthofuse {

// `s` without leading and trailing white space.
std::string Trim(const std::string& s);

// The fields of one CSV line split at every comma, each trimmed: "a, b," gives
// {"a", "b", ""}; "" gives {""}. No quoting (none of orthofuse's CSV formats needs it).
std::vector<std::string> SplitCsv(const std::string& line);

}  // namespace orthofuse
