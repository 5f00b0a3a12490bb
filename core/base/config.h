#pragma once

#include <yaml-cpp/yaml.h>

#include <memory>
#include <set>
#include <string>
#include <vector>

#include "core/base/input_error.h"

namespace orthofuse {

// A section of a YAML configuration file, with the file name and the dotted key path it sits
// at, so that every error names the file, the line and the key. Reading a key marks it
// known; CheckNoUnknownKeys() on the root then rejects every key nobody read (a typo such as
// `gps.defualt_hacc_m` is an error, not a silently ignored line).
//
//   ConfigNode root = ConfigNode::LoadFile("config/default.yaml");
//   ConfigNode gps = root.Section("gps");
//   gps.Get("default_hacc_m", &options.default_hacc_m);
//   ...
//   root.CheckNoUnknownKeys();
//
// Not thread-safe; configuration is read once at start-up.
class ConfigNode {
 public:
  // Parses a YAML file. Throws InputError (file, line) on a syntax error, and when the top
  // level is not a mapping.
  static ConfigNode LoadFile(const std::string& path);
  // Parses YAML text; `name` stands for the file in messages.
  static ConfigNode LoadString(const std::string& yaml, const std::string& name);

  // The mapping at `key` (an empty section when the key is absent). Throws if it is there
  // but not a mapping.
  ConfigNode Section(const std::string& key) const;
  bool Has(const std::string& key) const;
  // Accepts `key` and everything below it without reading it (informational sections).
  void Ignore(const std::string& key) const;

  // If `key` is present, converts it into *value; leaves *value as it is otherwise.
  // Throws InputError naming file, line and key when the type is wrong.
  void Get(const std::string& key, bool* value) const;
  void Get(const std::string& key, int* value) const;
  void Get(const std::string& key, int64_t* value) const;
  void Get(const std::string& key, double* value) const;
  void Get(const std::string& key, std::string* value) const;
  void Get(const std::string& key, std::vector<double>* value) const;
  void Get(const std::string& key, std::vector<std::string>* value) const;

  // Throws InputError at `key` (its line when present) with `reason`.
  [[noreturn]] void Fail(const std::string& key, const std::string& reason) const;

  // Runs options.Check(&reason); on failure throws naming the key. Check()'s reason starts
  // with the offending field's name ("default_hacc_m: must be > 0"), which is looked up
  // here for its line.
  template <typename Options>
  void Validate(const Options& options) const {
    std::string reason;
    if (!options.Check(&reason)) {
      const size_t colon = reason.find(':');
      const std::string field = colon == std::string::npos ? "" : reason.substr(0, colon);
      Fail(field, colon == std::string::npos ? reason : reason.substr(colon + 2));
    }
  }

  // Throws InputError naming the first key of the whole file (any depth) that no Get() or
  // Section() asked for. Call on the root after every component has read its section.
  void CheckNoUnknownKeys() const;

  const std::string& file() const { return state_->file; }
  // The YAML node itself, e.g. to merge command-line overrides into a file's content.
  const YAML::Node& yaml() const { return node_; }
  // The dotted path of this section ("" for the root, "gps", "blender.weights").
  const std::string& path() const { return path_; }

 private:
  struct State {
    std::string file;
    std::set<std::string> known;  // dotted paths that were read
  };
  ConfigNode(std::shared_ptr<State> state, YAML::Node node, std::string path);

  YAML::Node Lookup(const std::string& key) const;  // marks the key known
  std::string KeyPath(const std::string& key) const;
  InputLocation Where(const YAML::Node& node) const;
  template <typename T>
  void GetScalar(const std::string& key, const char* type_name, T* value) const;
  void CheckUnknown(const YAML::Node& node, const std::string& path) const;

  std::shared_ptr<State> state_;
  YAML::Node node_;
  std::string path_;
};

}  // namespace orthofuse
