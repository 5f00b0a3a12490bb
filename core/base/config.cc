#include "core/base/config.h"

#include <fstream>

namespace orthofuse {

ConfigNode::ConfigNode(std::shared_ptr<State> state, YAML::Node node, std::string path)
    : state_(std::move(state)), node_(std::move(node)), path_(std::move(path)) {}

ConfigNode ConfigNode::LoadString(const std::string& yaml, const std::string& name) {
  auto state = std::make_shared<State>();
  state->file = name;
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw InputError(InputLocation{name, e.mark.line + 1, -1},
                     "YAML syntax error: " + e.msg);
  }
  if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);  // an empty file is no options
  if (!root.IsMap()) throw InputError(name, "the top level must be a mapping of sections");
  return ConfigNode(state, root, "");
}

ConfigNode ConfigNode::LoadFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "cannot open configuration file");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return LoadString(text, path);
}

std::string ConfigNode::KeyPath(const std::string& key) const {
  return path_.empty() ? key : path_ + "." + key;
}

InputLocation ConfigNode::Where(const YAML::Node& node) const {
  const int line = node.IsDefined() ? node.Mark().line : -1;
  return InputLocation{state_->file, line >= 0 ? line + 1 : 0, -1};
}

YAML::Node ConfigNode::Lookup(const std::string& key) const {
  state_->known.insert(KeyPath(key));
  if (!node_.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
  return node_[key];
}

void ConfigNode::Ignore(const std::string& key) const {
  state_->known.insert(KeyPath(key));
  state_->known.insert(KeyPath(key) + ".*");
}

bool ConfigNode::Has(const std::string& key) const {
  return node_.IsMap() && node_[key].IsDefined() && !node_[key].IsNull();
}

void ConfigNode::Fail(const std::string& key, const std::string& reason) const {
  const YAML::Node n = node_.IsMap() && !key.empty() ? node_[key] : node_;
  InputLocation where = Where(n);
  throw InputError(where, "key '" + (key.empty() ? path_ : KeyPath(key)) + "': " + reason);
}

ConfigNode ConfigNode::Section(const std::string& key) const {
  YAML::Node n = Lookup(key);
  if (!n.IsDefined() || n.IsNull()) return ConfigNode(state_, YAML::Node(YAML::NodeType::Map),
                                                      KeyPath(key));
  if (!n.IsMap()) Fail(key, "expected a mapping (a section of keys)");
  return ConfigNode(state_, n, KeyPath(key));
}

template <typename T>
void ConfigNode::GetScalar(const std::string& key, const char* type_name, T* value) const {
  const YAML::Node n = Lookup(key);
  if (!n.IsDefined() || n.IsNull()) return;
  if (!n.IsScalar()) Fail(key, std::string("expected ") + type_name);
  try {
    *value = n.as<T>();
  } catch (const YAML::Exception&) {
    Fail(key, std::string("expected ") + type_name + ", got '" + n.Scalar() + "'");
  }
}

void ConfigNode::Get(const std::string& key, bool* value) const {
  GetScalar(key, "true or false", value);
}
void ConfigNode::Get(const std::string& key, int* value) const {
  GetScalar(key, "an integer", value);
}
void ConfigNode::Get(const std::string& key, int64_t* value) const {
  GetScalar(key, "an integer", value);
}
void ConfigNode::Get(const std::string& key, double* value) const {
  GetScalar(key, "a number", value);
}
void ConfigNode::Get(const std::string& key, std::string* value) const {
  GetScalar(key, "a string", value);
}

void ConfigNode::Get(const std::string& key, std::vector<double>* value) const {
  const YAML::Node n = Lookup(key);
  if (!n.IsDefined() || n.IsNull()) return;
  if (!n.IsSequence()) Fail(key, "expected a list of numbers, e.g. [0.1, -0.2]");
  std::vector<double> out;
  for (const auto& item : n) {
    try {
      out.push_back(item.as<double>());
    } catch (const YAML::Exception&) {
      Fail(key, "expected a list of numbers; '" + (item.IsScalar() ? item.Scalar() : "?") +
                    "' is not a number");
    }
  }
  *value = out;
}

void ConfigNode::Get(const std::string& key, std::vector<std::string>* value) const {
  const YAML::Node n = Lookup(key);
  if (!n.IsDefined() || n.IsNull()) return;
  if (!n.IsSequence()) Fail(key, "expected a list of strings, e.g. [csv, nmea]");
  std::vector<std::string> out;
  for (const auto& item : n) {
    if (!item.IsScalar()) Fail(key, "expected a list of strings");
    out.push_back(item.Scalar());
  }
  *value = out;
}

void ConfigNode::CheckUnknown(const YAML::Node& node, const std::string& path) const {
  if (!node.IsMap()) return;
  for (const auto& kv : node) {
    const std::string key = kv.first.as<std::string>();
    const std::string full = path.empty() ? key : path + "." + key;
    if (state_->known.count(full) == 0) {
      throw InputError(Where(kv.first), "unknown key '" + full + "'");
    }
    if (state_->known.count(full + ".*") == 0) CheckUnknown(kv.second, full);
  }
}

void ConfigNode::CheckNoUnknownKeys() const { CheckUnknown(node_, path_); }

}  // namespace orthofuse
