#pragma once

// Strict YAML configuration reading.
//
// A Config wraps one YAML mapping and remembers which keys were read. Values
// are read into fields that already hold their defaults (the options structs
// of each module), so a file may override only some keys. Everything that can
// go wrong names the file, the key path and what was expected:
//   configs/terrain.yaml: terrain.stairs.step_height[1]: expected a number in
//   [0, 1], got 'high' (line 12)
// RejectUnknownKeys() makes a typo an error instead of a silently kept default.

#include <yaml-cpp/yaml.h>

#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <set>
#include <string>
#include <string_view>
#include <vector>

namespace stride {

class Config {
 public:
  /// Parses a YAML file whose top level must be a mapping.
  /// @throws InputError if the file cannot be read or is not valid YAML.
  static Config LoadFile(const std::string& path);
  /// Parses YAML text; `source` names it in messages (e.g. a file name).
  /// @throws InputError if the text is not valid YAML or not a mapping.
  static Config FromString(const std::string& text, const std::string& source);

  /// The file (or source) and the dotted key path of this node, for messages.
  const std::string& source() const { return source_; }
  const std::string& path() const { return path_; }
  /// "file: path" — the prefix of every message about this node.
  std::string Where(std::string_view key = {}) const;

  bool Has(std::string_view key) const;
  /// Keys of this mapping, in file order.
  std::vector<std::string> Keys() const;

  /// A nested mapping. Required: @throws InputError if absent or not a mapping.
  Config Child(std::string_view key) const;
  /// Like Child() but returns an empty mapping (with the right path) if absent.
  Config ChildOrEmpty(std::string_view key) const;

  // Optional scalar reads: when `key` is present its value replaces `*value`
  // after checks; when absent `*value` keeps its default. Bounds are inclusive.
  // @throws InputError on a wrong type or a value out of bounds.
  void Read(std::string_view key, double* value,
            double min = -std::numeric_limits<double>::infinity(),
            double max = std::numeric_limits<double>::infinity()) const;
  void Read(std::string_view key, int* value, int min = std::numeric_limits<int>::min(),
            int max = std::numeric_limits<int>::max()) const;
  void Read(std::string_view key, std::int64_t* value,
            std::int64_t min = std::numeric_limits<std::int64_t>::min(),
            std::int64_t max = std::numeric_limits<std::int64_t>::max()) const;
  void Read(std::string_view key, bool* value) const;
  void Read(std::string_view key, std::string* value) const;
  /// A string that must be one of `allowed`.
  void ReadChoice(std::string_view key, std::string* value,
                  const std::vector<std::string>& allowed) const;
  /// A fixed-length list of numbers, each within [min, max].
  template <std::size_t N>
  void Read(std::string_view key, std::array<double, N>* value,
            double min = -std::numeric_limits<double>::infinity(),
            double max = std::numeric_limits<double>::infinity()) const {
    std::vector<double> v(value->begin(), value->end());
    ReadList(key, &v, N, N, min, max);
    for (std::size_t i = 0; i < N; ++i) (*value)[i] = v[i];
  }
  /// A list of numbers with a length in [min_len, max_len], each in [min, max].
  void ReadList(std::string_view key, std::vector<double>* value, std::size_t min_len,
                std::size_t max_len, double min = -std::numeric_limits<double>::infinity(),
                double max = std::numeric_limits<double>::infinity()) const;
  /// A list of strings, each one of `allowed` (no check when `allowed` is empty).
  void ReadStringList(std::string_view key, std::vector<std::string>* value,
                      const std::vector<std::string>& allowed = {}) const;

  /// A list of mappings (e.g. legs of a robot), each as a Config with path key[i].
  std::vector<Config> ChildList(std::string_view key) const;

  /// Marks `key` as known without reading it (a caller handles it itself).
  void MarkUsed(std::string_view key) const;
  /// @throws InputError naming every key of this mapping that nothing read.
  void RejectUnknownKeys() const;

  /// The YAML node itself, for callers that need to serialise it.
  const YAML::Node& node() const { return node_; }

  [[noreturn]] void Fail(std::string_view key, const std::string& expected,
                         const YAML::Node& got) const;

 private:
  Config(YAML::Node node, std::string source, std::string path);
  YAML::Node Lookup(std::string_view key) const;
  /// A mapping key's text. @throws InputError if the key is not a scalar.
  std::string KeyName(const YAML::Node& key) const;
  std::string KeyPath(std::string_view key) const;

  YAML::Node node_;
  std::string source_;
  std::string path_;
  std::shared_ptr<std::set<std::string>> used_;
};

}  // namespace stride
