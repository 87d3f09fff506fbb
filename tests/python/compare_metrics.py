#!/usr/bin/python3
"""Asserts that two models of one metrics.json score the same to a tolerance.

    compare_metrics.py METRICS.json MODEL_A MODEL_B TOL
Compares every number of both models' host and all-agent metrics and their
accumulators (RMSE, ADE, FDE, misses, counts); exits 1 naming the first
difference above TOL.
"""
import json
import math
import sys


def walk(a, b, path, tol, out):
    if isinstance(a, dict):
        if set(a) != set(b):
            out.append(f"{path}: keys differ ({sorted(set(a) ^ set(b))})")
            return
        for k in a:
            walk(a[k], b[k], f"{path}.{k}", tol, out)
    elif isinstance(a, list):
        if len(a) != len(b):
            out.append(f"{path}: lengths {len(a)} and {len(b)}")
            return
        for i, (x, y) in enumerate(zip(a, b)):
            walk(x, y, f"{path}[{i}]", tol, out)
    elif isinstance(a, (int, float)) and not isinstance(a, bool):
        if not (math.isfinite(a) and math.isfinite(b) and abs(a - b) <= tol * max(1.0, abs(a))):
            out.append(f"{path}: {a!r} vs {b!r}")


def main():
    path, ma, mb, tol = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])
    models = json.load(open(path))["models"]
    for m in (ma, mb):
        if m not in models:
            sys.exit(f"{path}: no model '{m}' (has {sorted(models)})")
    a = {k: v for k, v in models[ma].items() if k not in ("model_spec", "timing")}
    b = {k: v for k, v in models[mb].items() if k not in ("model_spec", "timing")}
    diffs = []
    walk(a, b, "", tol, diffs)
    if diffs:
        print(f"{path}: {ma} and {mb} differ in {len(diffs)} numbers, first: " + "; ".join(diffs[:5]))
        sys.exit(1)
    rmse5 = models[ma]["host"]["rmse_m"]["5"]
    print(f"{path}: {ma} == {mb} to {tol} in every number (host RMSE 5 s {rmse5:.6f} m, "
          f"{models[ma]['host']['predictions']} host predictions)")


if __name__ == "__main__":
    main()
