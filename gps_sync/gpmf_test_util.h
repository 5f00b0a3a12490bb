#pragma once

// Builds GPMF payloads byte by byte for the tests (big-endian KLV, values padded to 4 bytes).

#include <cstdint>
#include <string>
#include <vector>

namespace orthofuse::gpmf_testing {

using Bytes = std::vector<uint8_t>;

inline void Put(Bytes* b, uint64_t v, int n) {
  for (int i = n - 1; i >= 0; --i) b->push_back(static_cast<uint8_t>((v >> (8 * i)) & 0xff));
}

// One KLV: key, type, struct size, repeat, then the value and its padding.
inline Bytes Klv(const std::string& key, char type, int struct_size, int repeat, const Bytes& value) {
  Bytes b(key.begin(), key.end());
  b.push_back(static_cast<uint8_t>(type));
  b.push_back(static_cast<uint8_t>(struct_size));
  Put(&b, static_cast<uint64_t>(repeat), 2);
  b.insert(b.end(), value.begin(), value.end());
  while (b.size() % 4 != 0) b.push_back(0);
  return b;
}

// A container (type 0, struct size 4) of already-built KLVs.
inline Bytes Nest(const std::string& key, const std::vector<Bytes>& children) {
  Bytes value;
  for (const Bytes& c : children) value.insert(value.end(), c.begin(), c.end());
  return Klv(key, 0, 4, static_cast<int>(value.size() / 4), value);
}

inline Bytes Text(const std::string& key, const std::string& text) {
  return Klv(key, 'c', 1, static_cast<int>(text.size()), Bytes(text.begin(), text.end()));
}

inline Bytes Int32s(const std::string& key, char type, const std::vector<int64_t>& values,
                    int per_sample) {
  Bytes value;
  for (const int64_t v : values) Put(&value, static_cast<uint64_t>(v), 4);
  return Klv(key, type, 4 * per_sample, static_cast<int>(values.size()) / per_sample, value);
}

inline Bytes Uint16(const std::string& key, int v) {
  Bytes value;
  Put(&value, static_cast<uint64_t>(v), 2);
  return Klv(key, 'S', 2, 1, value);
}

}  // namespace orthofuse::gpmf_testing
