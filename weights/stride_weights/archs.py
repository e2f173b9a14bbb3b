"""Architectures as `stride.arch` layer graphs (the JSON stored in a weights
file). One description serves both PyTorch (GraphNet builds modules from it)
and the C++ engine (which parses the same JSON), so they cannot drift apart.

Node names are the tensor prefixes: node "conv1" owns "conv1.weight", ...
"""

ARCH_FORMAT = "stride.arch/1"


def _conv(name, inp, cin, cout, k, bias=False, stride=1, padding=0, dilation=1, zero_sum=False):
    node = {"name": name, "op": "conv2d", "input": inp, "in_channels": cin, "out_channels": cout,
            "kernel": [k, k], "stride": [stride, stride], "padding": [padding, padding],
            "dilation": [dilation, dilation], "bias": bias}
    if zero_sum:
        node["zero_sum"] = True
    return node


def _bn(name, inp, channels):
    return {"name": name, "op": "batchnorm", "input": inp, "channels": channels, "eps": 1e-5}


def _lrelu(name, inp, slope=0.3):
    return {"name": name, "op": "leaky_relu", "input": inp, "negative_slope": slope}


def _linear(name, inp, fin, fout, bias=False):
    return {"name": name, "op": "linear", "input": inp, "in_features": fin, "out_features": fout,
            "bias": bias}


def _artplanner_head(features, nodes, trunk=64, branches=None):
    """ArtPlanner's edge head: 10 motion features -> 16 (+BN), concat with the
    map feature, a shared trunk (+BN, LeakyReLU), three branches (+BN,
    LeakyReLU) -> 1 with ReLU (energy), ReLU (time), sigmoid (success
    probability). Full network: trunk 64, branches 32; light: trunk 48,
    branches 24, 24 and 36 (success)."""
    branches = branches or {"energy": 32, "time": 32, "success": 32}
    nodes += [
        {"name": "motion", "op": "motion_features", "input": "edges"},
        _linear("motion_fc", "motion", 10, 16),
        _bn("motion_bn", "motion_fc", 16),
        {"name": "joined", "op": "concat", "inputs": ["feature", "motion_bn"]},
        _linear("trunk_fc", "joined", features + 16, trunk),
        _bn("trunk_bn", "trunk_fc", trunk),
        _lrelu("trunk_act", "trunk_bn"),
    ]
    final = {"energy": "relu", "time": "relu", "success": "sigmoid"}
    outputs = {}
    for branch, act in final.items():
        width = branches[branch]
        nodes += [
            _linear(f"{branch}_fc1", "trunk_act", trunk, width),
            _bn(f"{branch}_bn1", f"{branch}_fc1", width),
            _lrelu(f"{branch}_act1", f"{branch}_bn1"),
            _linear(f"{branch}_fc2", f"{branch}_act1", width, 1, bias=True),
            {"name": f"{branch}_out", "op": act, "input": f"{branch}_fc2"},
        ]
        outputs[branch] = f"{branch}_out"
    return outputs


def artplanner(c1=32, c2=64, c6=64, name="artplanner", trunk=64, branches=None):
    """ArtPlanner's CNN: unpadded bias-free convs, each followed by BatchNorm;
    LeakyReLU(0.3) after the second conv and after each from the third on."""
    m = [
        _conv("conv1", "heights", 1, c1, 3), _bn("bn1", "conv1", c1),
        _conv("conv2", "bn1", c1, c1, 3), _bn("bn2", "conv2", c1), _lrelu("act2", "bn2"),
        {"name": "pool1", "op": "maxpool2d", "input": "act2", "kernel": [2, 2], "stride": [2, 2]},
        _conv("conv3", "pool1", c1, c2, 3), _bn("bn3", "conv3", c2), _lrelu("act3", "bn3"),
        _conv("conv4", "act3", c2, c2, 3), _bn("bn4", "conv4", c2), _lrelu("act4", "bn4"),
        {"name": "pool2", "op": "maxpool2d", "input": "act4", "kernel": [3, 3], "stride": [1, 1]},
        _conv("conv5", "pool2", c2, c2, 3), _bn("bn5", "conv5", c2), _lrelu("act5", "bn5"),
        _conv("conv6", "act5", c2, c6, 15), _bn("bn6", "conv6", c6), _lrelu("act6", "bn6"),
        {"name": "drop", "op": "dropout", "input": "act6", "p": 0.5},
    ]
    head = []
    outputs = _artplanner_head(c6, head, trunk, branches)
    return {"format": ARCH_FORMAT, "name": name,
            "map_pass": {"input": "heights", "output": "drop", "nodes": m},
            "edge_head": {"outputs": outputs, "nodes": head}}


def artplanner_light():
    return artplanner(24, 48, 48, name="artplanner_light", trunk=48,
                      branches={"energy": 24, "time": 24, "success": 36})


def stride_small(padded=False):
    """stride's own small network: a zero-sum first kernel (the prediction does
    not change when a constant is added to the map), a dilated conv, a strided
    conv, average pooling and ELU; receptive field 41 cells, feature stride 4.
    `padded`: zero padding on the strided and the last conv (feature windows
    then hang over the map border: offset -13)."""
    m = [
        _conv("conv1", "heights", 1, 16, 5, bias=True, zero_sum=True),
        {"name": "act1", "op": "elu", "input": "conv1", "alpha": 1.0},
        _conv("conv2", "act1", 16, 24, 3, stride=2, padding=1 if padded else 0), _bn("bn2", "conv2", 24),
        _lrelu("act2", "bn2", 0.1),
        _conv("conv3", "act2", 24, 32, 3, dilation=2), _bn("bn3", "conv3", 32),
        {"name": "act3", "op": "relu", "input": "bn3"},
        {"name": "pool", "op": "avgpool2d", "input": "act3", "kernel": [2, 2], "stride": [2, 2]},
        _conv("conv4", "pool", 32, 32, 7, bias=True, padding=3 if padded else 0),
        {"name": "act4", "op": "tanh", "input": "conv4"},
    ]
    head = [
        {"name": "motion", "op": "motion_features", "input": "edges"},
        _linear("motion_fc", "motion", 10, 16, bias=True),
        {"name": "motion_act", "op": "softplus", "input": "motion_fc"},
        {"name": "joined", "op": "concat", "inputs": ["feature", "motion_act"]},
        _linear("trunk_fc", "joined", 48, 32, bias=True), _bn("trunk_bn", "trunk_fc", 32),
        {"name": "trunk_act", "op": "elu", "input": "trunk_bn"},
    ]
    outputs = {}
    for branch, act in {"time": "softplus", "energy": "softplus", "risk": "sigmoid"}.items():
        head += [_linear(f"{branch}_fc", "trunk_act", 32, 1, bias=True),
                 {"name": f"{branch}_out", "op": act, "input": f"{branch}_fc"}]
        outputs[branch] = f"{branch}_out"
    return {"format": ARCH_FORMAT, "name": "stride_small_padded" if padded else "stride_small",
            "map_pass": {"input": "heights", "output": "act4", "nodes": m},
            "edge_head": {"outputs": outputs, "nodes": head}}


def stride_net():
    """stride's default cost network: ArtPlanner's receptive field (50 cells,
    2 m at 4 cm) and feature stride (2), at ~1/19 of its map-pass operations.
    A zero-sum first kernel makes it blind to a constant height offset, so one
    map pass serves starts at every height while training patches are relative
    to their start. Dilated 3x3 convolutions (1, 2, 4, 4) after one pooling
    replace ArtPlanner's 15x15 layer; receptive field 3 +1 (pool) +4 +8 +16 +16
    +2 (2x2) = 50."""
    m = [
        _conv("conv1", "heights", 1, 16, 3, bias=True, zero_sum=True),
        {"name": "act1", "op": "elu", "input": "conv1", "alpha": 1.0},
        {"name": "pool1", "op": "maxpool2d", "input": "act1", "kernel": [2, 2], "stride": [2, 2]},
        _conv("conv2", "pool1", 16, 32, 3), _bn("bn2", "conv2", 32), _lrelu("act2", "bn2", 0.1),
        _conv("conv3", "act2", 32, 32, 3, dilation=2), _bn("bn3", "conv3", 32), _lrelu("act3", "bn3", 0.1),
        _conv("conv4", "act3", 32, 32, 3, dilation=4), _bn("bn4", "conv4", 32), _lrelu("act4", "bn4", 0.1),
        _conv("conv5", "act4", 32, 32, 3, dilation=4), _bn("bn5", "conv5", 32), _lrelu("act5", "bn5", 0.1),
        _conv("conv6", "act5", 32, 48, 2, bias=True),
        {"name": "act6", "op": "elu", "input": "conv6", "alpha": 1.0},
    ]
    head = [
        {"name": "motion", "op": "motion_features", "input": "edges"},
        _linear("motion_fc", "motion", 10, 16, bias=True),
        {"name": "motion_act", "op": "elu", "input": "motion_fc", "alpha": 1.0},
        {"name": "joined", "op": "concat", "inputs": ["feature", "motion_act"]},
        _linear("trunk_fc", "joined", 64, 64, bias=True), _bn("trunk_bn", "trunk_fc", 64),
        _lrelu("trunk_act", "trunk_bn", 0.1),
    ]
    outputs = {}
    for branch, act in {"time": "softplus", "energy": "softplus", "risk": "sigmoid"}.items():
        head += [_linear(f"{branch}_fc1", "trunk_act", 64, 32, bias=True),
                 _lrelu(f"{branch}_act", f"{branch}_fc1", 0.1),
                 _linear(f"{branch}_fc2", f"{branch}_act", 32, 1, bias=True),
                 {"name": f"{branch}_out", "op": act, "input": f"{branch}_fc2"}]
        outputs[branch] = f"{branch}_out"
    return {"format": ARCH_FORMAT, "name": "stride_net",
            "map_pass": {"input": "heights", "output": "act6", "nodes": m},
            "edge_head": {"outputs": outputs, "nodes": head}}


def map_pass_flops(arch, rows=200, cols=200):
    """Multiply-adds x 2 of the map pass's convolutions over a rows x cols map."""
    h, w, flops = rows, cols, 0
    for node in arch["map_pass"]["nodes"]:
        if node["op"] == "conv2d":
            k, d = node["kernel"][0], node.get("dilation", [1, 1])[0]
            s, p = node.get("stride", [1, 1])[0], node.get("padding", [0, 0])[0]
            h = (h + 2 * p - (k - 1) * d - 1) // s + 1
            w = (w + 2 * p - (k - 1) * d - 1) // s + 1
            flops += 2 * h * w * k * k * node["in_channels"] * node["out_channels"]
        elif node["op"] in ("maxpool2d", "avgpool2d"):
            k, s = node["kernel"][0], node.get("stride", node["kernel"])[0]
            h, w = (h - k) // s + 1, (w - k) // s + 1
    return flops


ARCHS = {"artplanner": artplanner, "artplanner_light": artplanner_light, "stride_small": stride_small,
         "stride_small_padded": lambda: stride_small(padded=True), "stride_net": stride_net}

# Map-input convention of each architecture (stride.input "heights").
HEIGHTS = {"artplanner": "raw", "artplanner_light": "raw", "stride_small": "relative",
           "stride_small_padded": "relative", "stride_net": "relative"}
# What the consumer subtracts from a map before the map pass (stride.input
# "reference"): raw-height networks saw patches within about a metre of 0
# (relative to the start, at random offsets of +-1 m), so a map is brought
# there by its median, as ArtPlanner's deployment brings its map to the robot.
# Relative networks (zero-sum first convolution) do not depend on an offset.
REFERENCE = {"raw": "map_median", "relative": "none"}


def get_arch(name):
    if name not in ARCHS:
        raise ValueError(f"unknown architecture '{name}' (known: {', '.join(sorted(ARCHS))})")
    return ARCHS[name]()
