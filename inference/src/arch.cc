#include "arch.h"

#include <cmath>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <set>

#include "strict_json.h"
#include "stride/core/error.h"

namespace stride::inference::arch {
namespace {

using nlohmann::json;

struct OpEntry {
  const char* name;
  Op op;
};
constexpr OpEntry kOps[] = {
    {"conv2d", Op::kConv2d},
    {"batchnorm", Op::kBatchNorm},
    {"linear", Op::kLinear},
    {"relu", Op::kRelu},
    {"leaky_relu", Op::kLeakyRelu},
    {"elu", Op::kElu},
    {"sigmoid", Op::kSigmoid},
    {"softplus", Op::kSoftplus},
    {"tanh", Op::kTanh},
    {"maxpool2d", Op::kMaxPool2d},
    {"avgpool2d", Op::kAvgPool2d},
    {"dropout", Op::kDropout},
    {"concat", Op::kConcat},
    {"motion_features", Op::kMotionFeatures},
};

int GetInt(const json& node, const char* key, const std::string& where, int lo, int hi) {
  if (!node.contains(key) || !node[key].is_number_integer())
    STRIDE_THROW_INPUT(where << ": '" << key << "' must be an integer");
  const bool in_range =
      node[key].is_number_unsigned()
          ? node[key].get<std::uint64_t>() <= static_cast<std::uint64_t>(hi)
          : node[key].get<std::int64_t>() >= lo && node[key].get<std::int64_t>() <= hi;
  const std::string v = node[key].dump();
  if (!in_range)
    STRIDE_THROW_INPUT(where << ": '" << key << "' must be in [" << lo << ", " << hi << "], got "
                             << v);
  return static_cast<int>(node[key].get<std::int64_t>());
}

void GetPair(const json& node, const char* key, int out[2], const std::string& where, int lo,
             int hi, bool required, int fallback) {
  if (!node.contains(key)) {
    if (required) STRIDE_THROW_INPUT(where << ": '" << key << "' is required");
    out[0] = out[1] = fallback;
    return;
  }
  const json& v = node[key];
  const json* parts[2]{&v, &v};
  if (v.is_array() && v.size() == 2) parts[0] = &v[0], parts[1] = &v[1];
  for (int i = 0; i < 2; ++i) {
    // Range-checked before narrowing: 2^32 + 3 must not become 3.
    if (!parts[i]->is_number_integer())
      STRIDE_THROW_INPUT(where << ": '" << key << "' must be an integer or [rows, cols], got "
                               << v.dump());
    const bool in_range =
        parts[i]->is_number_unsigned()
            ? parts[i]->get<std::uint64_t>() <= static_cast<std::uint64_t>(hi)
            : parts[i]->get<std::int64_t>() >= lo && parts[i]->get<std::int64_t>() <= hi;
    if (!in_range)
      STRIDE_THROW_INPUT(where << ": '" << key << "' must be in [" << lo << ", " << hi << "], got "
                               << v.dump());
    out[i] = static_cast<int>(parts[i]->get<std::int64_t>());
  }
}

void CheckKeys(const json& node, const std::set<std::string>& allowed, const std::string& where) {
  for (const auto& [key, value] : node.items()) {
    (void)value;
    if (!allowed.count(key)) STRIDE_THROW_INPUT(where << ": unknown key '" << key << "'");
  }
}

Node ParseNode(const json& j, const std::string& section) {
  if (!j.is_object()) STRIDE_THROW_INPUT(section << ": every node must be an object");
  if (!j.contains("name") || !j["name"].is_string() || j["name"].get<std::string>().empty())
    STRIDE_THROW_INPUT(section << ": a node lacks a non-empty string 'name'");
  Node n;
  n.name = j["name"].get<std::string>();
  const std::string where = section + ": node '" + n.name + "'";
  if (!j.contains("op") || !j["op"].is_string())
    STRIDE_THROW_INPUT(where << ": 'op' must be a string");
  const std::string op = j["op"].get<std::string>();
  bool known = false;
  for (const OpEntry& e : kOps)
    if (op == e.name) n.op = e.op, known = true;
  if (!known) {
    std::string list;
    for (const OpEntry& e : kOps) list += std::string(list.empty() ? "" : ", ") + e.name;
    STRIDE_THROW_INPUT(where << ": unknown layer op '" << op << "' (known: " << list << ")");
  }
  if (j.contains("input") == j.contains("inputs"))
    STRIDE_THROW_INPUT(
        where << ": exactly one of 'input' (a name) or 'inputs' (names) is required");
  if (j.contains("input")) {
    if (!j["input"].is_string()) STRIDE_THROW_INPUT(where << ": 'input' must be a string");
    n.inputs.push_back(j["input"].get<std::string>());
  } else {
    if (!j["inputs"].is_array() || j["inputs"].empty())
      STRIDE_THROW_INPUT(where << ": 'inputs' must be a non-empty array of names");
    for (const json& s : j["inputs"]) {
      if (!s.is_string()) STRIDE_THROW_INPUT(where << ": 'inputs' must be an array of names");
      n.inputs.push_back(s.get<std::string>());
    }
  }
  if (n.op != Op::kConcat && n.inputs.size() != 1)
    STRIDE_THROW_INPUT(where << ": op '" << op << "' takes exactly one input");
  std::set<std::string> allowed{"name", "op", "input", "inputs"};
  constexpr int kMaxChannels = 1 << 16;
  switch (n.op) {
    case Op::kConv2d:
      allowed.insert({"in_channels", "out_channels", "kernel", "stride", "padding", "dilation",
                      "bias", "zero_sum"});
      n.in_channels = GetInt(j, "in_channels", where, 1, kMaxChannels);
      n.out_channels = GetInt(j, "out_channels", where, 1, kMaxChannels);
      GetPair(j, "kernel", n.kernel, where, 1, 255, true, 1);
      GetPair(j, "stride", n.stride, where, 1, 16, false, 1);
      GetPair(j, "padding", n.padding, where, 0, 255, false, 0);
      GetPair(j, "dilation", n.dilation, where, 1, 64, false, 1);
      break;
    case Op::kLinear:
      allowed.insert({"in_features", "out_features", "bias"});
      n.in_channels = GetInt(j, "in_features", where, 1, kMaxChannels);
      n.out_channels = GetInt(j, "out_features", where, 1, kMaxChannels);
      break;
    case Op::kBatchNorm:
      allowed.insert({"channels", "eps"});
      n.out_channels = GetInt(j, "channels", where, 1, kMaxChannels);
      if (j.contains("eps")) {
        if (!j["eps"].is_number() || !(j["eps"].get<double>() > 0.0))
          STRIDE_THROW_INPUT(where << ": 'eps' must be a number > 0");
        n.eps = j["eps"].get<double>();
      }
      break;
    case Op::kLeakyRelu:
    case Op::kElu: {
      const char* key = n.op == Op::kLeakyRelu ? "negative_slope" : "alpha";
      allowed.insert(key);
      n.alpha = n.op == Op::kLeakyRelu ? 0.01f : 1.0f;
      if (j.contains(key)) {
        // Converted to float only when it fits (a larger double is UB to narrow).
        if (!j[key].is_number() || !(std::abs(j[key].get<double>()) <= 1e6))
          STRIDE_THROW_INPUT(where << ": '" << key << "' must be a number in [-1e6, 1e6]");
        n.alpha = static_cast<float>(j[key].get<double>());
      }
      break;
    }
    case Op::kMaxPool2d:
    case Op::kAvgPool2d:
      allowed.insert({"kernel", "stride"});
      GetPair(j, "kernel", n.kernel, where, 1, 255, true, 1);
      GetPair(j, "stride", n.stride, where, 1, 255, false, 0);
      if (!j.contains("stride")) n.stride[0] = n.kernel[0], n.stride[1] = n.kernel[1];
      break;
    case Op::kDropout:
      allowed.insert("p");
      break;
    default:
      break;
  }
  if (n.op == Op::kConv2d || n.op == Op::kLinear) {
    if (j.contains("bias")) {
      if (!j["bias"].is_boolean()) STRIDE_THROW_INPUT(where << ": 'bias' must be true or false");
      n.bias = j["bias"].get<bool>();
    }
  }
  if (n.op == Op::kConv2d && j.contains("zero_sum")) {
    if (!j["zero_sum"].is_boolean())
      STRIDE_THROW_INPUT(where << ": 'zero_sum' must be true or false");
    n.zero_sum = j["zero_sum"].get<bool>();
  }
  CheckKeys(j, allowed, where);
  return n;
}

std::vector<Node> ParseNodes(const json& section, const std::string& where) {
  if (!section.contains("nodes") || !section["nodes"].is_array() || section["nodes"].empty())
    STRIDE_THROW_INPUT(where << ": 'nodes' must be a non-empty array");
  std::vector<Node> nodes;
  for (const json& j : section["nodes"]) nodes.push_back(ParseNode(j, where));
  return nodes;
}

std::string GetName(const json& j, const char* key, const std::string& where) {
  if (!j.contains(key) || !j[key].is_string() || j[key].get<std::string>().empty())
    STRIDE_THROW_INPUT(where << ": '" << key << "' must be a node name");
  return j[key].get<std::string>();
}

}  // namespace

const char* OpName(Op op) {
  for (const OpEntry& e : kOps)
    if (e.op == op) return e.name;
  return "?";
}

Arch ParseArch(const std::string& json_text, const std::string& what) {
  const std::string where = what + ": stride.arch";
  // Duplicate keys are refused, as in the safetensors header: nlohmann would
  // keep the last one silently, so two readers could see two graphs.
  const json j = ParseStrictJson(json_text, where);
  if (!j.is_object()) STRIDE_THROW_INPUT(where << " must be a JSON object");
  CheckKeys(j, {"format", "name", "map_pass", "edge_head"}, where);
  if (!j.contains("format") || j["format"] != "stride.arch/1")
    STRIDE_THROW_INPUT(where << ": 'format' must be \"stride.arch/1\"");
  Arch a;
  a.name = GetName(j, "name", where);
  if (!j.contains("map_pass") || !j["map_pass"].is_object())
    STRIDE_THROW_INPUT(where << ": 'map_pass' must be an object");
  if (!j.contains("edge_head") || !j["edge_head"].is_object())
    STRIDE_THROW_INPUT(where << ": 'edge_head' must be an object");
  const json& map = j["map_pass"];
  const json& head = j["edge_head"];
  CheckKeys(map, {"input", "output", "nodes"}, where + ".map_pass");
  CheckKeys(head, {"outputs", "nodes"}, where + ".edge_head");
  a.map_input = GetName(map, "input", where + ".map_pass");
  a.map_output = GetName(map, "output", where + ".map_pass");
  a.map_nodes = ParseNodes(map, where + ".map_pass");
  a.head_nodes = ParseNodes(head, where + ".edge_head");
  if (!head.contains("outputs") || !head["outputs"].is_object())
    STRIDE_THROW_INPUT(where << ".edge_head: 'outputs' must be an object");
  const json& out = head["outputs"];
  const std::string owhere = where + ".edge_head.outputs";
  CheckKeys(out, {"time", "energy", "success", "risk"}, owhere);
  a.time_output = GetName(out, "time", owhere);
  a.energy_output = GetName(out, "energy", owhere);
  if (out.contains("success") == out.contains("risk"))
    STRIDE_THROW_INPUT(owhere << ": exactly one of 'success' or 'risk' is required");
  a.risk_is_success = out.contains("success");
  a.risk_output = GetName(out, a.risk_is_success ? "success" : "risk", owhere);
  return a;
}

}  // namespace stride::inference::arch
