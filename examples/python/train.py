#!/usr/bin/python3
"""Train MyPredictor on `iaknn generate` output (train.h5 / val.h5).

    /usr/bin/python3 examples/python/train.py --data runs/data-smoke --out my_model.pt

Uses Debian's python3-torch and python3-h5py only.
"""
import argparse
import json
import sys
import time

import h5py
import numpy as np
import torch

from my_model import MyPredictor


def load_split(path):
    with h5py.File(path, "r") as f:
        attrs = {k: f.attrs[k] for k in ("history_frames", "horizon_frames", "agents", "feature_names")}
        raw = attrs["feature_names"]  # one comma-separated string
        names = (raw.decode() if isinstance(raw, bytes) else str(raw)).split(",")
        data = {k: torch.from_numpy(f[k][()]) for k in ("inputs", "input_mask", "targets", "target_mask")}
    return data, int(attrs["history_frames"]), int(attrs["horizon_frames"]), int(attrs["agents"]), names


def masked_rmse(pred, targets, mask):
    d2 = ((pred - targets) ** 2).sum(-1)
    m = mask.float()
    return torch.sqrt((d2 * m).sum() / m.sum().clamp(min=1.0))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True, help="directory written by `iaknn generate`")
    ap.add_argument("--out", required=True, help="weights file to write (torch.save)")
    ap.add_argument("--epochs", type=int, default=20)
    ap.add_argument("--batch", type=int, default=64)
    ap.add_argument("--lr", type=float, default=2e-3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    torch.manual_seed(a.seed)
    torch.set_num_threads(a.threads)

    train, H, L, N, names = load_split(f"{a.data}/train.h5")
    val, *_ = load_split(f"{a.data}/val.h5")
    if train["inputs"].shape[0] == 0:
        sys.exit(f"error: {a.data}/train.h5 holds no windows")
    model = MyPredictor(H, L, N, names)
    # Normalisation over observed agent-frames only (padding is zeros).
    x = train["inputs"].reshape(-1, len(names))
    seen = train["input_mask"].reshape(-1) > 0
    model.feature_mean.copy_(x[seen].mean(0))
    model.feature_std.copy_(x[seen].std(0).clamp(min=1e-3))

    opt = torch.optim.Adam(model.parameters(), lr=a.lr)
    W = train["inputs"].shape[0]
    t0 = time.time()
    for epoch in range(a.epochs):
        model.train()
        order = torch.randperm(W)
        for i in range(0, W, a.batch):
            b = order[i:i + a.batch]
            out = model(train["inputs"][b], train["input_mask"][b])
            loss = masked_rmse(out["mean"], train["targets"][b], train["target_mask"][b])
            opt.zero_grad()
            loss.backward()
            opt.step()
        model.eval()
        with torch.no_grad():
            v = masked_rmse(model(val["inputs"], val["input_mask"])["mean"], val["targets"], val["target_mask"])
        print(f"epoch {epoch + 1}/{a.epochs}: train rmse {loss.item():.3f} m, val rmse {v.item():.3f} m "
              f"({time.time() - t0:.0f} s)", flush=True)
    torch.save({"state_dict": model.state_dict(),
                "config": {"history_frames": H, "horizon_frames": L, "agents": N, "feature_names": names},
                "seed": a.seed, "data": a.data, "val_rmse_m": v.item()}, a.out)
    print(json.dumps({"out": a.out, "train_windows": W, "val_rmse_m": round(v.item(), 4)}))


if __name__ == "__main__":
    main()
