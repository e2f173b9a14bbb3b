#!/usr/bin/env python3
"""Trains a cost network on stride datasets and exports it as a weights file.

  python3 weights/train.py --data DIR [DIR ...] --arch NAME --out W.safetensors

The validation set is split by terrain (a terrain's samples are all train or
all validation), so no terrain is seen on both sides. Losses: mean squared
error of time and energy normalised by the datasets' maxima, on samples with
a success (masked where NaN) and divided by the labels' variance, and binary
cross-entropy of the predicted risk against the failure fraction. Each batch
sample is turned by a random symmetry of the grid (quarter turns, mirror);
the learning rate decays on a cosine; BatchNorm statistics are recomputed on
training samples after every epoch. Early stopping on the validation loss; the
best epoch is exported through export.py with stride.normalization and
stride.provenance (dataset manifest hashes, seed, command line) filled in.
A report (JSON, and a PNG of loss curves, risk calibration and predicted
against true time) goes beside the weights unless --report says otherwise.
"""

import argparse
import hashlib
import json
import os
import sys
import tempfile
import time

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import export  # noqa: E402
import stride_dataset  # noqa: E402
from stride_weights import archs  # noqa: E402
from stride_weights.graph_net import GraphNet, geometry, wrap_angle  # noqa: E402

RAW_HEIGHT_ARCHS = {"artplanner", "artplanner_light"}  # took raw heights (stride.input.heights = raw)


def fail(message):
    print(f"train.py: error: {message}", file=sys.stderr)
    sys.exit(2)


def split_by_terrain(terrain_id, source, val_fraction, seed):
    """True for validation samples: a hash of (source, terrain, seed) decides per terrain."""
    key = (source.astype(np.uint64) << np.uint64(40)) ^ terrain_id.astype(np.uint64) ^ np.uint64(seed * 0x9E3779B1)
    h = (key * np.uint64(0x9E3779B97F4A7C15)) >> np.uint64(40)
    return (h % np.uint64(1000)).astype(np.float64) < val_fraction * 1000


def losses(pred, labels, mask, scale=(1.0, 1.0)):
    """Per-sample loss terms: masked MSE of normalised time and energy (each
    divided by `scale`, the training labels' variance, so each term reads as
    1 - R^2 and neither is drowned by the risk term), BCE of risk."""
    se = (pred[:, :2] - labels[:, :2]) ** 2 * mask / torch.tensor(scale, dtype=pred.dtype)
    risk = pred[:, 2].clamp(1e-6, 1 - 1e-6)
    bce = -(labels[:, 2] * torch.log(risk) + (1 - labels[:, 2]) * torch.log(1 - risk))
    return se[:, 0], se[:, 1], bce


def augment(patch, start, goal, rng):
    """A random symmetry of the square grid per sample (4 rotations x mirror).

    The world is isotropic and the robot left-right symmetric, so turning the
    patch (world-aligned, axis 2 along +x, axis 3 along +y) by k quarter turns
    counter-clockwise, and the edge with it, leaves the labels' distribution
    unchanged; so does mirroring y -> -y. Returns new tensors.
    """
    patch, start, goal = patch.clone(), start.clone(), goal.clone()
    g = rng.integers(0, 8, len(patch))
    for code in range(1, 8):
        sel = torch.from_numpy(np.flatnonzero(g == code))
        if len(sel) == 0:
            continue
        k, mirror = code % 4, code >= 4
        p, s, e = patch[sel], start[sel], goal[sel]
        d = e[:, :2] - s[:, :2]
        ys, ye = s[:, 2], e[:, 2]
        if mirror:
            p = torch.flip(p, dims=(3,))
            d = torch.stack([d[:, 0], -d[:, 1]], 1)
            ys, ye = -ys, -ye
        p = torch.rot90(p, k, dims=(2, 3))
        c, sn = [[1, 0], [0, 1], [-1, 0], [0, -1]][k]
        d = torch.stack([c * d[:, 0] - sn * d[:, 1], sn * d[:, 0] + c * d[:, 1]], 1)
        turn = k * np.pi / 2
        ys = wrap_angle(ys + turn)
        ye = wrap_angle(ye + turn)
        patch[sel] = p.contiguous()
        start[sel] = torch.stack([s[:, 0], s[:, 1], ys], 1)
        goal[sel] = torch.stack([s[:, 0] + d[:, 0], s[:, 1] + d[:, 1], ye], 1)
    return patch, start, goal


def training_batch(ds, b, augmented, raw, rng):
    """Patches and edges of samples `b` as training sees them: a random grid
    symmetry each (augmented) and, for raw-height networks, a random height."""
    patch, start, goal = ds.patch[b], ds.start[b], ds.goal[b]
    if augmented:
        patch, start, goal = augment(patch, start, goal, rng)
    if raw:  # raw-height networks see patches at random absolute heights
        patch = patch + torch.from_numpy(rng.uniform(-1, 1, (len(b), 1, 1, 1)).astype(np.float32))
    return patch, start, goal


def forward(net, patch, start, goal):
    feature = net.map_pass(patch)[:, :, 0, 0]
    return net.head(feature, torch.cat([start, goal], dim=1))


def evaluate(net, ds, indices, batch, scale=(1.0, 1.0)):
    net.eval()
    preds, total = [], np.zeros(3)
    with torch.no_grad():
        for k in range(0, len(indices), batch):
            b = indices[k:k + batch]
            patch, start, goal, labels, mask = ds.patch[b], ds.start[b], ds.goal[b], ds.labels[b], ds.mask[b]
            p = forward(net, patch, start, goal)
            lt, le, lr = losses(p, labels, mask, scale)
            total += [lt.sum().item(), le.sum().item(), lr.sum().item()]
            preds.append(p.numpy())
    n = max(1, len(indices))
    return total / n, (np.concatenate(preds) if preds else np.zeros((0, 3)))


def recalibrate_batchnorm(net, ds, indices, batch, raw, augmented, rng):
    """Sets every BatchNorm's running statistics to their exact average over
    `indices` (training samples, as training sees them) at the current weights.
    The running averages of training trail the weights and swing with the
    batch's terrain mix; validation and the exported file use these instead."""
    bns = [m for m in net.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    if not bns:
        return
    saved = [m.momentum for m in bns]
    for m in bns:
        m.reset_running_stats()
        m.momentum = None  # cumulative average
    net.train()
    with torch.no_grad():
        for k in range(0, len(indices), batch):
            b = torch.from_numpy(indices[k:k + batch])
            if len(b) < 2:
                continue
            forward(net, *training_batch(ds, b, augmented, raw, rng))
    for m, mom in zip(bns, saved):
        m.momentum = mom
    net.eval()


def auroc(score, positive):
    """Area under the ROC curve (ties count half); None without both classes."""
    score, positive = np.asarray(score, np.float64), np.asarray(positive, bool)
    n_pos, n_neg = int(positive.sum()), int((~positive).sum())
    if n_pos == 0 or n_neg == 0:
        return None
    order = np.argsort(score, kind="mergesort")
    ranks = np.empty(len(score))
    sorted_scores = score[order]
    # Average ranks over ties.
    _, first, counts = np.unique(sorted_scores, return_index=True, return_counts=True)
    for f, c in zip(first, counts):
        ranks[order[f:f + c]] = f + (c + 1) / 2.0
    return float((ranks[positive].sum() - n_pos * (n_pos + 1) / 2.0) / (n_pos * n_neg))


def validation_metrics(pred, labels, mask):
    """The planner's view of the validation set: risk AUROC (positive: failure
    fraction > 0.5), Brier score, R^2 of normalised time and energy on successes."""
    known = mask[:, 0] > 0
    r2 = lambda y, p: float(1 - ((y - p) ** 2).mean() / y.var()) if len(y) > 1 and y.var() > 0 else None  # noqa: E731
    return {"risk_auroc": auroc(pred[:, 2], labels[:, 2] > 0.5),
            "risk_brier": float(((pred[:, 2] - labels[:, 2]) ** 2).mean()),
            "time_r2": r2(labels[known, 0], pred[known, 0]),
            "energy_r2": r2(labels[known, 1], pred[known, 1])}


def write_report(path_json, history, val_pred, val_labels, val_mask, metrics, meta):
    bins = np.linspace(0, 1, 11)
    calib = []
    for lo, hi in zip(bins[:-1], bins[1:]):
        sel = (val_pred[:, 2] >= lo) & (val_pred[:, 2] < hi if hi < 1 else val_pred[:, 2] <= hi)
        calib.append({"predicted": float(val_pred[sel, 2].mean()) if sel.any() else None,
                      "observed": float(val_labels[sel, 2].mean()) if sel.any() else None, "samples": int(sel.sum())})
    known = val_mask[:, 0] > 0
    report = dict(meta, validation=metrics, history=history,
                  risk_calibration=calib,
                  time_pairs=np.stack([val_labels[known, 0], val_pred[known, 0]], 1)[:2000].tolist())
    with open(path_json, "w") as f:
        json.dump(report, f, indent=1)
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("train.py: matplotlib missing (python3-matplotlib): no PNG report", file=sys.stderr)
        return None
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.5))
    ep = [h["epoch"] for h in history]
    ax[0].plot(ep, [h["train_loss"] for h in history], label="train")
    ax[0].plot(ep, [h["val_loss"] for h in history], label="validation")
    ax[0].set(xlabel="epoch", ylabel="loss", title="loss")
    ax[0].legend()
    pts = [(c["predicted"], c["observed"]) for c in calib if c["predicted"] is not None]
    if pts:
        ax[1].plot(*zip(*pts), "o-", label="network")
    ax[1].plot([0, 1], [0, 1], "k--", lw=1, label="ideal")
    ax[1].set(xlabel="predicted risk", ylabel="observed failure fraction", title="risk calibration (validation)")
    ax[1].legend()
    ax[2].scatter(val_labels[known, 0], val_pred[known, 0], s=4, alpha=0.5)
    ax[2].plot([0, 1], [0, 1], "k--", lw=1)
    ax[2].set(xlabel="true time / time_max", ylabel="predicted", title="time (validation, successes)")
    fig.tight_layout()
    png = os.path.splitext(path_json)[0] + ".png"
    fig.savefig(png, dpi=100)
    return png


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", nargs="+", required=True, help="dataset directories (stride datagen --out)")
    p.add_argument("--arch", required=True, choices=sorted(archs.ARCHS))
    p.add_argument("--out", required=True, help="weights file to write (.safetensors)")
    p.add_argument("--epochs", type=int, default=40, help="epochs of the cosine schedule (fewer on early stop)")
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--weight-decay", type=float, default=1e-5)
    p.add_argument("--val-fraction", type=float, default=0.15, help="share of terrains held out for validation")
    p.add_argument("--patience", type=int, default=10, help="epochs without validation improvement before stopping")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=0, help="torch threads (0: all cores)")
    p.add_argument("--bn-samples", type=int, default=4096,
                   help="training samples over which BatchNorm statistics are recomputed after each epoch")
    p.add_argument("--no-augment", dest="augment", action="store_false",
                   help="train without the grid's symmetries (quarter turns, mirror) as augmentation")
    p.add_argument("--allow-incomplete", action="store_true", help="train on datasets still being generated")
    p.add_argument("--report", help="report JSON (default: beside --out); a PNG goes next to it")
    args = p.parse_args(argv)
    if not args.out.endswith(".safetensors"):
        fail(f"--out: expected a path ending in .safetensors, got '{args.out}'")
    if not 0 < args.val_fraction < 1:
        fail(f"--val-fraction: expected a number in (0, 1), got {args.val_fraction}")
    if args.threads > 0:
        torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)

    arch = archs.get_arch(args.arch)
    rf, stride, offset = geometry(arch)
    try:
        manifests = stride_dataset.load_manifests(args.data)
        for d, m in zip(args.data, manifests):
            patch = m["patch"]
            if patch["size"] != rf or patch["feature_stride"] != stride or offset != 0:
                fail(f"{d}: patches are {patch['size']} cells at feature stride {patch['feature_stride']}, "
                     f"but {args.arch} has a receptive field of {rf} cells at stride {stride} (offset {offset})")
            if abs(patch["resolution"] - export.RESOLUTION) > 1e-9:
                fail(f"{d}: resolution {patch['resolution']} m differs from the {export.RESOLUTION} m the weights declare")
        ds = stride_dataset.StrideDataset(args.data, verify=True, require_complete=not args.allow_incomplete)
    except stride_dataset.DatasetError as e:
        fail(str(e))
    val = split_by_terrain(ds.terrain_id, ds.source, args.val_fraction, args.seed)
    train_idx, val_idx = np.flatnonzero(~val), np.flatnonzero(val)
    if len(train_idx) < 2 or len(val_idx) == 0:
        fail(f"{len(ds)} samples on {len(np.unique(ds.terrain_id))} terrains: too few to split "
             "into training and validation terrains")

    known = ds.mask[train_idx, 0].numpy() > 0
    scale = tuple(max(1e-6, float(ds.labels[train_idx][known, k].var())) for k in (0, 1))
    net = GraphNet(arch)
    opt = torch.optim.AdamW(net.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    # Cosine decay to 5% of --lr over --epochs: late epochs refine instead of jump.
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda e: 0.05 + 0.95 * 0.5 * (1 + np.cos(np.pi * min(e, args.epochs) / args.epochs)))
    calib_rng = np.random.default_rng(args.seed + 1)
    calib_idx = train_idx[calib_rng.permutation(len(train_idx))[:args.bn_samples]]
    rng = np.random.default_rng(args.seed)
    raw = args.arch in RAW_HEIGHT_ARCHS
    history, best, best_state, since_best = [], float("inf"), None, 0
    start_time = time.time()
    for epoch in range(1, args.epochs + 1):
        net.train()
        order = rng.permutation(train_idx)
        total, n = 0.0, 0
        for k in range(0, len(order), args.batch):
            b = torch.from_numpy(order[k:k + args.batch])
            if len(b) < 2:
                continue  # BatchNorm needs two samples
            pred = forward(net, *training_batch(ds, b, args.augment, raw, rng))
            lt, le, lr_ = losses(pred, ds.labels[b], ds.mask[b], scale)
            loss = (lt + le + lr_).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += loss.item() * len(b)
            n += len(b)
        sched.step()
        recalibrate_batchnorm(net, ds, calib_idx, args.batch, raw, args.augment,
                              np.random.default_rng(args.seed + 2))
        val_terms, _ = evaluate(net, ds, val_idx, args.batch, scale)
        val_loss = float(val_terms.sum())
        history.append({"epoch": epoch, "train_loss": total / max(1, n), "val_loss": val_loss,
                        "val_time": val_terms[0], "val_energy": val_terms[1], "val_risk": val_terms[2]})
        elapsed = time.time() - start_time
        eta = elapsed / epoch * (args.epochs - epoch)
        print(f"epoch {epoch}/{args.epochs}: train {total / max(1, n):.4f}, validation {val_loss:.4f}"
              f"{' (best)' if val_loss < best else ''}, {elapsed:.0f} s, ETA {eta:.0f} s", file=sys.stderr, flush=True)
        if val_loss < best - 1e-6:
            best, since_best = val_loss, 0
            best_state = {k: v.detach().clone() for k, v in net.state_dict().items()}
        else:
            since_best += 1
            if since_best >= args.patience:
                print(f"early stop: no validation improvement for {args.patience} epochs", file=sys.stderr)
                break
    net.load_state_dict(best_state)

    provenance = {
        "datasets": [{"directory": os.path.basename(os.path.normpath(d)), "config_hash": m["config_hash"],
                      "manifest_sha256": hashlib.sha256(open(os.path.join(d, "manifest.json"), "rb").read()).hexdigest(),
                      "samples": m["samples_completed"]} for d, m in zip(args.data, manifests)],
        "seed": args.seed, "command": " ".join(os.path.basename(a) if os.path.isabs(a) else a for a in sys.argv),
        "epochs": len(history), "best_val_loss": best, "train_samples": int(len(train_idx)),
        "val_samples": int(len(val_idx)), "val_terrains": int(len(np.unique(ds.terrain_id[val_idx]))),
    }
    with tempfile.TemporaryDirectory() as tmp:
        ckpt = os.path.join(tmp, "checkpoint.pt")
        torch.save({"state_dict": net.state_dict(), "normalization": ds.normalization, "provenance": provenance}, ckpt)
        export.main(["--arch", args.arch, "--checkpoint", ckpt, "--out", args.out])
    _, val_pred = evaluate(net, ds, val_idx, args.batch)
    report = args.report or os.path.splitext(args.out)[0] + ".report.json"
    val_labels, val_mask = ds.labels[val_idx].numpy(), ds.mask[val_idx].numpy()
    metrics = validation_metrics(val_pred, val_labels, val_mask)
    png = write_report(report, history, val_pred, val_labels, val_mask, metrics,
                       {"arch": args.arch, "normalization": ds.normalization, "provenance": provenance})
    print("validation: " + ", ".join(f"{k} {v:.3f}" for k, v in metrics.items() if v is not None), file=sys.stderr)
    print(f"wrote {args.out}; report {report}{' and ' + png if png else ''}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
