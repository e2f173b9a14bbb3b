#!/usr/bin/env python3
"""Converts an ArtPlanner motion-cost network (a PyTorch state dict) to a stride weights file.

  python3 weights/convert_artplanner.py IN.pt OUT.safetensors [--time-max S] [--energy-max J]

ArtPlanner publishes two networks, "full" (32/64 channels, 1,035,779
parameters) and "light" (24/48, 583,767); the variant is told from the tensor
shapes. Its modules map onto stride's `artplanner` / `artplanner_light`
architectures one to one:

  init_conv1..5 (+_bn)   -> conv1..5, bn1..5       map pass, 3x3
  init_flatten (+_bn)    -> conv6, bn6             map pass, 15x15
  tar0_conv1 (+_bn)      -> motion_fc, motion_bn   1x1 conv = linear on the 10 motion features
  out0_conv1 (+_bn)      -> trunk_fc, trunk_bn
  out1_conv1/2/3 (+_bn)  -> energy/time/success_fc1, _bn1
  out2_conv1/2/3         -> energy/time/success_fc2

Its network took raw heights in metres at 4 cm and predicted time and energy
in the units it was trained on; --time-max and --energy-max (default 1) are
the factors stride multiplies them by to report seconds and joules. The
planner's edge cost uses the network's outputs as they are, as ArtPlanner did.
"""

import argparse
import os
import sys
import tempfile

import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import export  # noqa: E402
from stride_weights import archs  # noqa: E402
from stride_weights.graph_net import GraphNet  # noqa: E402

MODULES = {f"init_conv{k}": f"conv{k}" for k in range(1, 6)}
MODULES.update({f"init_conv{k}_bn": f"bn{k}" for k in range(1, 6)})
MODULES.update({"init_flatten": "conv6", "init_flatten_bn": "bn6",
                "tar0_conv1": "motion_fc", "tar0_conv1_bn": "motion_bn",
                "out0_conv1": "trunk_fc", "out0_conv1_bn": "trunk_bn"})
for _k, _branch in enumerate(("energy", "time", "success"), start=1):
    MODULES.update({f"out1_conv{_k}": f"{_branch}_fc1", f"out1_conv{_k}_bn": f"{_branch}_bn1",
                    f"out2_conv{_k}": f"{_branch}_fc2"})
THEIRS = {ours: theirs for theirs, ours in MODULES.items()}
VARIANTS = {32: "artplanner", 24: "artplanner_light"}


class ConversionError(ValueError):
    pass


def load_state_dict(path):
    try:
        obj = torch.load(path, map_location="cpu")
    except FileNotFoundError:
        raise ConversionError(f"{path}: no such file") from None
    except Exception as e:  # a torch.load failure says little about which file
        raise ConversionError(f"{path}: not a PyTorch file ({type(e).__name__}: {e})") from None
    if isinstance(obj, torch.nn.Module):
        obj = obj.state_dict()
    if isinstance(obj, dict) and "state_dict" in obj and isinstance(obj["state_dict"], dict):
        obj = obj["state_dict"]
    if not isinstance(obj, dict) or not all(isinstance(v, torch.Tensor) for v in obj.values()):
        raise ConversionError(f"{path}: expected a state dict (names to tensors), got {type(obj).__name__}")
    # Checkpoints saved from nn.DataParallel prefix every name with "module.".
    return {k[len("module."):] if k.startswith("module.") else k: v for k, v in obj.items()}


def convert(state, source="state dict"):
    """ArtPlanner state dict -> (arch name, GraphNet with its weights)."""
    first = state.get("init_conv1.weight")
    if first is None:
        raise ConversionError(f"{source}: no 'init_conv1.weight': not an ArtPlanner motion-cost network")
    name = VARIANTS.get(first.shape[0])
    if name is None:
        raise ConversionError(f"{source}: init_conv1 has {first.shape[0]} channels; ArtPlanner's networks "
                              f"have {' or '.join(map(str, VARIANTS))}")
    net = GraphNet(archs.get_arch(name))
    target = net.state_dict()
    new, used = {}, set()
    for key in target:
        layer, param = key[len("layers."):].split(".", 1)
        src = f"{THEIRS[layer]}.{param}"
        if param == "num_batches_tracked":
            new[key] = state.get(src, torch.tensor(0, dtype=torch.long))
            used.add(src)
            continue
        if src not in state:
            raise ConversionError(f"{source}: missing '{src}' (needed for {name}.{layer}.{param})")
        t = state[src].detach().to(torch.float32)
        if t.dim() == 4 and target[key].dim() == 2:  # 1x1 conv -> linear
            if t.shape[2:] != (1, 1):
                raise ConversionError(f"{source}: '{src}' has kernel {tuple(t.shape[2:])}, expected 1x1")
            t = t[:, :, 0, 0]
        if t.shape != target[key].shape:
            raise ConversionError(f"{source}: '{src}' has shape {tuple(t.shape)}, {name} expects "
                                  f"{tuple(target[key].shape)}")
        new[key] = t.contiguous()
        used.add(src)
    extra = sorted(k for k in state if k not in used)
    if extra:
        raise ConversionError(f"{source}: tensors {name} has no place for: {', '.join(extra[:8])}"
                              f"{' ...' if len(extra) > 8 else ''}")
    net.load_state_dict(new)
    net.eval()
    return name, net


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("input", help="ArtPlanner state dict (.pt)")
    p.add_argument("output", help="stride weights file to write (.safetensors)")
    p.add_argument("--time-max", type=float, default=1.0, help="seconds per unit of the network's time output")
    p.add_argument("--energy-max", type=float, default=1.0, help="joules per unit of its energy output")
    args = p.parse_args(argv)
    if not args.output.endswith(".safetensors"):
        print(f"convert_artplanner.py: error: OUT: expected a path ending in .safetensors, got '{args.output}'",
              file=sys.stderr)
        return 2
    for flag, value in (("--time-max", args.time_max), ("--energy-max", args.energy_max)):
        if not value > 0:
            print(f"convert_artplanner.py: error: {flag}: expected > 0, got {value}", file=sys.stderr)
            return 2
    try:
        name, net = convert(load_state_dict(args.input), args.input)
    except ConversionError as e:
        print(f"convert_artplanner.py: error: {e}", file=sys.stderr)
        return 2
    provenance = {"converted_from": os.path.basename(args.input), "original": "ArtPlanner " + name}
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = os.path.join(tmp, "checkpoint.pt")
        torch.save({"state_dict": net.state_dict(), "provenance": provenance,
                    "normalization": {"time_max": args.time_max, "energy_max": args.energy_max}}, ckpt)
        export.main(["--arch", name, "--checkpoint", ckpt, "--out", args.output])
    return 0


if __name__ == "__main__":
    sys.exit(main())
