#pragma once

// JSON parsing that refuses duplicate keys in any object (nlohmann keeps the
// last one silently otherwise): the safetensors header and every JSON
// metadata entry of a weights file (stride.arch, stride.input, ...).

#include <nlohmann/json.hpp>
#include <string>

namespace stride::inference {

/// @throws InputError "<where> is not valid JSON (...)" or
/// "<where>: duplicate key 'k'".
nlohmann::json ParseStrictJson(const char* begin, const char* end, const std::string& where);

inline nlohmann::json ParseStrictJson(const std::string& text, const std::string& where) {
  return ParseStrictJson(text.data(), text.data() + text.size(), where);
}

}  // namespace stride::inference
