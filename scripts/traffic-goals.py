#!/usr/bin/env python3
"""Counts the traffic-statistic goals an `iaknn realism` report meets.

The 50 statistics of README "Traffic statistics" (headway quantiles and
distributions by speed band, smoothed kinematics, stop-and-go, lane
changes): a scalar meets its goal within +-15 % of the real value, a
distribution at KS <= 0.1. Usage:

  scripts/traffic-goals.py DIR/realism.json [observed|truth] [--list]

`observed` (default) or `truth` picks which simulated side of the report
is scored; --list prints the statistics that miss.
"""
import json
import sys

# Realism statistics that are not traffic goals: the sensor's noise
# signature and residuals, raw (unsmoothed) kinematics, the headways of all
# speed bands pooled, and lane changes per hour (per km is the goal).
NOT_GOALS = {"speed_mps", "accel_mps2", "time_headway_s", "space_headway_m",
             "lane_change.per_vehicle_h"}


def main(argv):
    args = [a for a in argv[1:] if not a.startswith("--")]
    if not args or len(args) > 2:
        sys.exit(__doc__)
    side = args[1] if len(args) > 1 else "observed"
    with open(args[0]) as f:
        report = json.load(f)
    met, missed = 0, []
    for s in report["statistics"]:
        name = s["name"]
        if name.startswith(("noise.", "residual.")) or name in NOT_GOALS:
            continue
        d = s["distance"].get(side)
        if d is None:
            continue
        if s["kind"] == "scalar":
            v = d.get("relative_difference")
            ok = v is not None and abs(v) <= 0.15
        else:
            v = d.get("ks")
            ok = v is not None and v <= 0.1
        if ok:
            met += 1
        else:
            missed.append((name, s["kind"], v))
    print(f"{met} of {met + len(missed)} goals met ({side})")
    if "--list" in argv:
        for name, kind, v in missed:
            print(f"  {name} ({kind}): {v}")


if __name__ == "__main__":
    main(sys.argv)
