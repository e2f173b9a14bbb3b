#!/usr/bin/env python3
"""Writes PyTorch's float32 activations of the graph language (elu, sigmoid,
softplus, tanh, leaky_relu, relu) on a spread of inputs, for the C++ test of
the engine's vector epilogues (a safetensors file: "x" and one tensor per
activation).

  make_activations.py --out activations.safetensors
"""

import argparse
import os
import sys

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "weights"))
from stride_weights import safetensors_io  # noqa: E402


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--out", required=True)
    a = p.parse_args()
    rng = np.random.default_rng(3)
    x = np.concatenate([np.linspace(-30, 30, 60001), rng.normal(0, 4, 20001),
                        np.geomspace(1e-20, 1e3, 500), -np.geomspace(1e-20, 1e3, 500),
                        [0.0, 19.99, 20.0, 20.01, 88.5, -88.5, 200.0, -200.0]]).astype(np.float32)
    t = torch.from_numpy(x)
    f = torch.nn.functional
    out = {"x": x,
           "relu": f.relu(t), "leaky_relu_0.1": f.leaky_relu(t, 0.1), "elu_1": f.elu(t, 1.0),
           "elu_0.7": f.elu(t, 0.7), "sigmoid": torch.sigmoid(t), "softplus": f.softplus(t),
           "tanh": torch.tanh(t)}
    safetensors_io.write(a.out, {k: np.ascontiguousarray(np.asarray(v, dtype=np.float32))
                                 for k, v in out.items()}, {})


if __name__ == "__main__":
    main()
