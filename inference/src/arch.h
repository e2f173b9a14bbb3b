#pragma once

// The layer graph of a weights file (`stride.arch` metadata), parsed and
// validated, before any tensor is looked at.
//
// {"format": "stride.arch/1", "name": "artplanner",
//  "map_pass":  {"input": "heights", "output": NODE, "nodes": [NODE_SPEC, ...]},
//  "edge_head": {"outputs": {"time": NODE, "energy": NODE, "success"|"risk": NODE},
//                "nodes": [NODE_SPEC, ...]}}
// NODE_SPEC: {"name": N, "op": OP, "input": N | "inputs": [N, ...], attributes}.
// The edge head's graph inputs are "feature" (the map pass output at the
// start) and "edges" (the raw 6-vector, read only by "motion_features").
// Tensors of node N are named "N.weight", "N.bias", ... (PyTorch state_dict).

#include <string>
#include <vector>

namespace stride::inference::arch {

enum class Op {
  kConv2d,
  kBatchNorm,
  kLinear,
  kRelu,
  kLeakyRelu,
  kElu,
  kSigmoid,
  kSoftplus,
  kTanh,
  kMaxPool2d,
  kAvgPool2d,
  kDropout,
  kConcat,
  kMotionFeatures
};

const char* OpName(Op op);

struct Node {
  std::string name;
  Op op{Op::kRelu};
  std::vector<std::string> inputs;
  // conv2d / linear / batchnorm
  int in_channels{0};
  int out_channels{0};  ///< also batchnorm's channel count
  bool bias{false};
  bool zero_sum{false};  ///< conv2d: every (out, in) kernel sums to zero
  // conv2d / pools: {rows, cols}
  int kernel[2]{1, 1};
  int stride[2]{1, 1};
  int padding[2]{0, 0};
  int dilation[2]{1, 1};
  float alpha{0.0f};  ///< leaky_relu negative slope, elu alpha
  double eps{1e-5};   ///< batchnorm
};

struct Arch {
  std::string name;
  std::string map_input;
  std::string map_output;
  std::vector<Node> map_nodes;
  std::vector<Node> head_nodes;
  std::string time_output;
  std::string energy_output;
  std::string risk_output;
  bool risk_is_success{false};  ///< the node gives P(success); risk = 1 - it
};

/// @throws InputError naming `what` and the offending node or key.
Arch ParseArch(const std::string& json_text, const std::string& what);

}  // namespace stride::inference::arch
