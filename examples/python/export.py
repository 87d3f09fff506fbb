#!/usr/bin/python3
"""Export trained weights (train.py) to TorchScript for `iaknn run --model`.

    /usr/bin/python3 examples/python/export.py --weights my_model.pt --out my.ts
    /usr/bin/python3 examples/python/export.py --cv --out cv.ts   # constant velocity, the contract's reference

torch.jit.script keeps the contract attributes (model_name, history_frames,
horizon_frames, agents, feature_names) that the harness checks on load.
"""
import argparse

import torch

from my_model import ConstantVelocity, MyPredictor


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--weights", help="file written by train.py")
    ap.add_argument("--cv", action="store_true", help="export constant velocity instead")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    if a.cv:
        model = ConstantVelocity()
    else:
        if not a.weights:
            ap.error("give --weights FILE (or --cv)")
        saved = torch.load(a.weights)
        c = saved["config"]
        model = MyPredictor(c["history_frames"], c["horizon_frames"], c["agents"], c["feature_names"])
        model.load_state_dict(saved["state_dict"])
    model.eval()
    scripted = torch.jit.script(model)
    scripted.save(a.out)
    print(f"wrote {a.out} (model '{scripted.model_name}')")


if __name__ == "__main__":
    main()
