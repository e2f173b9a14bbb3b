#!/usr/bin/env python3
"""Writes a convolution case for the C++ test of the FFT convolution: a
random input [cin, H, W], kernel [cout, cin, k, k] and bias (float32), and
their valid convolution computed by PyTorch in float64 from the same float32
values (stored rounded to float32, 6e-8 relative), as a safetensors file.

  make_fft_case.py --cin 16 --cout 24 --kernel 15 --rows 61 --cols 50 --out case.safetensors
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
    for name in ("cin", "cout", "kernel", "rows", "cols"):
        p.add_argument("--" + name, type=int, required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True)
    a = p.parse_args()
    rng = np.random.default_rng(a.seed)
    x = rng.normal(0, 1, (a.cin, a.rows, a.cols)).astype(np.float32)
    w = (rng.normal(0, 1, (a.cout, a.cin, a.kernel, a.kernel)) / (a.kernel * np.sqrt(a.cin))).astype(np.float32)
    b = rng.normal(0, 0.1, (a.cout,)).astype(np.float32)
    y = torch.nn.functional.conv2d(torch.from_numpy(x).double()[None], torch.from_numpy(w).double(),
                                   torch.from_numpy(b).double())[0].numpy()
    safetensors_io.write(a.out, {"input": x, "weight": w, "bias": b, "output": np.ascontiguousarray(y)}, {})


if __name__ == "__main__":
    main()
