#include "stride/core/config.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "stride/core/error.h"

namespace stride {
namespace {

std::string Describe(const YAML::Node& node) {
  if (!node.IsDefined() || node.IsNull()) return "nothing";
  if (node.IsScalar()) return "'" + node.Scalar() + "'";
  if (node.IsSequence()) return "a list";
  if (node.IsMap()) return "a mapping";
  return "an unknown node";
}

std::string LineOf(const YAML::Node& node) {
  if (!node.IsDefined()) return "";
  const YAML::Mark mark = node.Mark();
  if (mark.line < 0) return "";
  return " (line " + std::to_string(mark.line + 1) + ")";
}

std::string FormatBounds(double min, double max) {
  std::ostringstream s;
  s.precision(12);
  if (std::isinf(min) && std::isinf(max)) return "";
  if (std::isinf(min)) {
    s << " <= " << max;
  } else if (std::isinf(max)) {
    s << " >= " << min;
  } else {
    s << " in [" << min << ", " << max << "]";
  }
  return s.str();
}

// A YAML scalar parsed as a finite double, or false. yaml-cpp's as<double>
// accepts "nan" and ".inf", which no stride setting wants.
bool ParseDouble(const YAML::Node& node, double* out) {
  if (!node.IsScalar()) return false;
  const std::string& text = node.Scalar();
  if (text.empty()) return false;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (end != text.c_str() + text.size() || !std::isfinite(v)) return false;
  *out = v;
  return true;
}

bool ParseInt64(const YAML::Node& node, std::int64_t* out) {
  if (!node.IsScalar()) return false;
  const std::string& text = node.Scalar();
  if (text.empty()) return false;
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(text.c_str(), &end, 10);
  if (end != text.c_str() + text.size() || errno == ERANGE) return false;
  *out = v;
  return true;
}

}  // namespace

Config::Config(YAML::Node node, std::string source, std::string path)
    : node_(std::move(node)),
      source_(std::move(source)),
      path_(std::move(path)),
      used_(std::make_shared<std::set<std::string>>()) {}

Config Config::LoadFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) STRIDE_THROW_INPUT(path << ": cannot read config file");
  std::stringstream buffer;
  buffer << in.rdbuf();
  return FromString(buffer.str(), path);
}

Config Config::FromString(const std::string& text, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    STRIDE_THROW_INPUT(source << ": invalid YAML at line " << e.mark.line + 1 << ", column "
                              << e.mark.column + 1 << ": " << e.msg);
  }
  if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  if (!root.IsMap())
    STRIDE_THROW_INPUT(source << ": expected a mapping at the top level, got " << Describe(root));
  return Config(root, source, "");
}

std::string Config::KeyPath(std::string_view key) const {
  if (path_.empty()) return std::string(key);
  if (key.empty()) return path_;
  if (key.front() == '[') return path_ + std::string(key);
  return path_ + "." + std::string(key);
}

std::string Config::Where(std::string_view key) const {
  const std::string p = KeyPath(key);
  return p.empty() ? source_ : source_ + ": " + p;
}

YAML::Node Config::Lookup(std::string_view key) const {
  // const operator[] on a YAML::Node never inserts.
  const YAML::Node& n = node_;
  return n[std::string(key)];
}

bool Config::Has(std::string_view key) const { return node_.IsMap() && Lookup(key).IsDefined(); }

std::string Config::KeyName(const YAML::Node& key) const {
  // YAML allows any node as a key ("? [a, b]: 1", "? {a: 1}: 2"); stride's keys are names.
  if (!key.IsScalar())
    STRIDE_THROW_INPUT(Where() << ": expected a name as key, got " << Describe(key)
                               << LineOf(key));
  return key.Scalar();
}

std::vector<std::string> Config::Keys() const {
  std::vector<std::string> keys;
  if (!node_.IsMap()) return keys;
  for (const auto& kv : node_) keys.push_back(KeyName(kv.first));
  return keys;
}

void Config::Fail(std::string_view key, const std::string& expected, const YAML::Node& got) const {
  STRIDE_THROW_INPUT(Where(key) << ": expected " << expected << ", got " << Describe(got)
                                << LineOf(got));
}

Config Config::Child(std::string_view key) const {
  used_->insert(std::string(key));
  YAML::Node n = Lookup(key);
  if (!n.IsDefined()) STRIDE_THROW_INPUT(Where(key) << ": missing (expected a mapping)");
  if (n.IsNull()) n = YAML::Node(YAML::NodeType::Map);
  if (!n.IsMap()) Fail(key, "a mapping", n);
  return Config(n, source_, KeyPath(key));
}

Config Config::ChildOrEmpty(std::string_view key) const {
  if (!Has(key)) return Config(YAML::Node(YAML::NodeType::Map), source_, KeyPath(key));
  return Child(key);
}

std::vector<Config> Config::ChildList(std::string_view key) const {
  used_->insert(std::string(key));
  const YAML::Node n = Lookup(key);
  if (!n.IsDefined()) STRIDE_THROW_INPUT(Where(key) << ": missing (expected a list of mappings)");
  if (!n.IsSequence()) Fail(key, "a list of mappings", n);
  std::vector<Config> out;
  for (std::size_t i = 0; i < n.size(); ++i) {
    const std::string item_key = std::string(key) + "[" + std::to_string(i) + "]";
    if (!n[i].IsMap()) Fail(item_key, "a mapping", n[i]);
    out.push_back(Config(n[i], source_, KeyPath(item_key)));
  }
  return out;
}

void Config::Read(std::string_view key, double* value, double min, double max) const {
  used_->insert(std::string(key));
  const YAML::Node n = Lookup(key);
  if (!n.IsDefined()) return;
  double v = 0;
  if (!ParseDouble(n, &v) || v < min || v > max) Fail(key, "a number" + FormatBounds(min, max), n);
  *value = v;
}

void Config::Read(std::string_view key, std::int64_t* value, std::int64_t min,
                  std::int64_t max) const {
  used_->insert(std::string(key));
  const YAML::Node n = Lookup(key);
  if (!n.IsDefined()) return;
  std::int64_t v = 0;
  if (!ParseInt64(n, &v) || v < min || v > max) {
    std::ostringstream b;
    b << "an integer";
    if (min != std::numeric_limits<std::int64_t>::min() ||
        max != std::numeric_limits<std::int64_t>::max())
      b << " in [" << min << ", " << max << "]";
    Fail(key, b.str(), n);
  }
  *value = v;
}

void Config::Read(std::string_view key, int* value, int min, int max) const {
  std::int64_t v = *value;
  Read(key, &v, static_cast<std::int64_t>(min), static_cast<std::int64_t>(max));
  *value = static_cast<int>(v);
}

void Config::Read(std::string_view key, bool* value) const {
  used_->insert(std::string(key));
  const YAML::Node n = Lookup(key);
  if (!n.IsDefined()) return;
  if (!n.IsScalar() || (n.Scalar() != "true" && n.Scalar() != "false"))
    Fail(key, "true or false", n);
  *value = n.Scalar() == "true";
}

void Config::Read(std::string_view key, std::string* value) const {
  used_->insert(std::string(key));
  const YAML::Node n = Lookup(key);
  if (!n.IsDefined()) return;
  if (!n.IsScalar()) Fail(key, "a string", n);
  *value = n.Scalar();
}

void Config::ReadChoice(std::string_view key, std::string* value,
                        const std::vector<std::string>& allowed) const {
  std::string v = *value;
  Read(key, &v);
  if (!Has(key)) return;
  for (const auto& a : allowed) {
    if (a == v) {
      *value = v;
      return;
    }
  }
  std::string list;
  for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
  Fail(key, "one of " + list, Lookup(key));
}

void Config::ReadList(std::string_view key, std::vector<double>* value, std::size_t min_len,
                      std::size_t max_len, double min, double max) const {
  used_->insert(std::string(key));
  const YAML::Node n = Lookup(key);
  if (!n.IsDefined()) return;
  std::ostringstream expected;
  if (min_len == max_len) {
    expected << "a list of " << min_len << " numbers";
  } else {
    expected << "a list of " << min_len << " to " << max_len << " numbers";
  }
  if (!n.IsSequence() || n.size() < min_len || n.size() > max_len) Fail(key, expected.str(), n);
  std::vector<double> out(n.size());
  for (std::size_t i = 0; i < n.size(); ++i) {
    const std::string item_key = std::string(key) + "[" + std::to_string(i) + "]";
    if (!ParseDouble(n[i], &out[i]) || out[i] < min || out[i] > max)
      Fail(item_key, "a number" + FormatBounds(min, max), n[i]);
  }
  *value = std::move(out);
}

void Config::ReadStringList(std::string_view key, std::vector<std::string>* value,
                            const std::vector<std::string>& allowed) const {
  used_->insert(std::string(key));
  const YAML::Node n = Lookup(key);
  if (!n.IsDefined()) return;
  if (!n.IsSequence()) Fail(key, "a list of strings", n);
  std::vector<std::string> out;
  for (std::size_t i = 0; i < n.size(); ++i) {
    const std::string item_key = std::string(key) + "[" + std::to_string(i) + "]";
    if (!n[i].IsScalar()) Fail(item_key, "a string", n[i]);
    const std::string s = n[i].Scalar();
    if (!allowed.empty()) {
      bool ok = false;
      for (const auto& a : allowed) ok = ok || a == s;
      if (!ok) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        Fail(item_key, "one of " + list, n[i]);
      }
    }
    out.push_back(s);
  }
  *value = std::move(out);
}

void Config::MarkUsed(std::string_view key) const { used_->insert(std::string(key)); }

void Config::RejectUnknownKeys() const {
  std::string unknown;
  for (const auto& kv : node_) {
    const std::string k = KeyName(kv.first);
    if (!used_->count(k))
      unknown += (unknown.empty() ? "'" : ", '") + KeyPath(k) + "'" + LineOf(kv.first);
  }
  if (!unknown.empty()) {
    std::string known;
    for (const auto& k : *used_) known += (known.empty() ? "" : ", ") + k;
    STRIDE_THROW_INPUT(source_ << ": unknown key " << unknown << " (known keys"
                               << (path_.empty() ? "" : " of " + path_) << ": " << known << ")");
  }
}

}  // namespace stride
