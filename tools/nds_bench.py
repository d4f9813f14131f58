#!/usr/bin/env python3
"""Speed of `ringaug eval` against the nuScenes devkit's functions on one 2000-frame case.

Generates (seeded) 2000 frames with 25 GT each (50,000) and 30 predictions each (60,000), writes
them as results JSON, then times in the same run:

* ours: the whole `ringaug eval --json` process (reading both files, validation, the overall
  evaluation and the three distance bands);
* devkit: `accumulate` for 3 classes x 4 thresholds plus `calc_ap` and `calc_tp`, overall only, on
  `EvalBoxes` already built in memory (building them and filtering are not timed).

Prints both times and the ratio, and checks that the overall terms agree within 1e-9.

    python3 tools/nds_bench.py [--frames 2000] [--repeat 3] [--min-ratio 50]
"""

from __future__ import annotations

import argparse
import json
import math
import random
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import nds_check  # noqa: E402  (the devkit helpers live there)


def quat(yaw: float) -> list[float]:
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def generate(frames: int, seed: int):
    rng = random.Random(seed)
    sizes = {"vehicle": [2.0, 4.6, 1.7], "pedestrian": [0.8, 0.9, 1.8], "cyclist": [0.7, 1.8, 1.7]}
    classes = ["vehicle"] * 15 + ["pedestrian"] * 7 + ["cyclist"] * 3
    gt, pred = {}, {}
    for f in range(frames):
        token = f"frame{f:05d}"
        g, p = [], []
        for c in classes:
            x, y = rng.uniform(-70, 70), rng.uniform(-70, 70)
            yaw = rng.uniform(-math.pi, math.pi)
            g.append({"translation": [x, y, 1.0], "size": sizes[c], "rotation": quat(yaw), "detection_name": c,
                      "num_pts": rng.randint(0, 100)})
            if rng.random() < 0.9:
                s = 0.3 + 0.7 * rng.random()
                p.append({"translation": [x + rng.gauss(0, 0.7), y + rng.gauss(0, 0.7), 1.0],
                          "size": [v * rng.uniform(0.8, 1.2) for v in sizes[c]],
                          "rotation": quat(yaw + rng.gauss(0, 0.2)), "detection_name": c,
                          "detection_score": round(s, 2)})
        while len(p) < 30:
            c = rng.choice(classes)
            p.append({"translation": [rng.uniform(-70, 70), rng.uniform(-70, 70), 1.0], "size": sizes[c],
                      "rotation": quat(rng.uniform(-3, 3)), "detection_name": c,
                      "detection_score": round(0.5 * rng.random(), 2)})
        gt[token], pred[token] = g, p
    return {"meta": {}, "results": gt}, {"meta": {"use_camera": True}, "results": pred}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=3, help="runs of ours (best is kept)")
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--min-ratio", type=float, default=0.0, help="fail when the speed-up is below this (e.g. 50)")
    args = ap.parse_args()

    dk = nds_check.import_devkit()
    cmd = nds_check.evaluator_command()
    gt, pred = generate(args.frames, args.seed)
    n_gt = sum(map(len, gt["results"].values()))
    n_pred = sum(map(len, pred["results"].values()))
    print(f"{args.frames} frames, {n_gt} GT, {n_pred} predictions; devkit import: {dk.mode}")
    class_range = {c: 75.0 for c in nds_check.CLASSES}
    with tempfile.TemporaryDirectory() as tmp:
        gp, pp = Path(tmp) / "gt.json", Path(tmp) / "pred.json"
        gp.write_text(json.dumps(gt))
        pp.write_text(json.dumps(pred))
        times = []
        ours = None
        for _ in range(max(1, args.repeat)):
            t0 = time.perf_counter()
            ours = nds_check.run_ours(cmd, gp, pp, [])
            times.append(time.perf_counter() - t0)
        t_ours = min(times)

    # The devkit: only its functions are timed, on boxes already in memory and filtered.
    spent = {"t": 0.0}

    def timed(fn):
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            r = fn(*a, **k)
            spent["t"] += time.perf_counter() - t0
            return r

        return wrapper

    dk.accumulate, dk.calc_ap, dk.calc_tp = timed(dk.accumulate), timed(dk.calc_ap), timed(dk.calc_tp)
    t0 = time.perf_counter()
    ref = nds_check.devkit_terms(dk, gt, pred, class_range, 1, None, None)
    t_total = time.perf_counter() - t0
    t_dev = spent["t"]

    diffs = [abs(ours[k] - ref[k]) for k in ("map", "mate", "mase", "maoe", "nds_star")]
    for c in nds_check.CLASSES:
        diffs += [abs(ours["per_class"][c][k] - ref["per_class"][c][k]) for k in ("ap", "ate", "ase", "aoe")]
    agree = max(diffs) <= 1e-9
    print(f"NDS* ours {ours['nds_star']:.6f}  devkit {ref['nds_star']:.6f}  max |diff| {max(diffs):.2g}")
    print(f"ringaug eval (whole process: parse, validate, overall + 3 bands): {t_ours * 1e3:.1f} ms (best of {len(times)})")
    print(f"devkit accumulate/calc_ap/calc_tp (overall only, boxes in memory): {t_dev:.2f} s "
          f"(with building DetectionBox/EvalBoxes: {t_total:.2f} s)")
    print(f"speed-up: {t_dev / t_ours:.0f}x")
    if not agree:
        print("terms disagree")
        return 1
    if t_dev / t_ours < args.min_ratio:
        print(f"speed-up below the required {args.min_ratio:.0f}x")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
