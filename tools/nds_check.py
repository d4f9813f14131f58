#!/usr/bin/env python3
"""Agreement of `ringaug eval` with the nuScenes devkit, term by term.

Generates many seeded cases in memory (jittered GT, misses, false positives, duplicates, tied
scores, scores of 0, exact-threshold and equidistant geometry, a class without GT, a class without
predictions, empty samples, samples absent from the predictions, shuffled sample order, boxes
beyond the range, GT with zero points, a camera rig), writes GT/prediction JSON to a temporary
folder, runs our evaluator on it, runs the devkit's own `accumulate`, `calc_ap` and `calc_tp` on
the same boxes built as `DetectionBox` / `EvalBoxes`, and compares every term (overall and per
distance band: mAP, mATE, mASE, mAOE, NDS*, and per class AP, AP at each threshold, ATE, ASE, AOE,
plus the GT/prediction counts exactly) within 1e-9.

Exit status 0 when all agree. The last line is `N passed, M failed` with N + M the number of
compared terms.

    pip install -r tools/requirements-eval.txt     # see that file for the minimal set
    python3 tools/nds_check.py [--cases 300] [--seed 1]

Our evaluator: `RINGAUG_BIN=/path/to/ringaug` (runs `ringaug eval`), or `NDS_EVAL_BIN=/path/to/
nds_eval`, or by default the eval crate's `nds_eval` example built with cargo.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import nds_devkit  # noqa: E402

TOL = 1e-9

WAYMO_RIG = {
    "cameras": [
        {"name": "FRONT", "yaw_deg": 0.2, "hfov_deg": 50.3},
        {"name": "FRONT_LEFT", "yaw_deg": 44.2, "hfov_deg": 50.0},
        {"name": "FRONT_RIGHT", "yaw_deg": -44.6, "hfov_deg": 50.3},
        {"name": "SIDE_LEFT", "yaw_deg": 89.2, "hfov_deg": 50.1},
        {"name": "SIDE_RIGHT", "yaw_deg": -90.1, "hfov_deg": 49.9},
    ]
}

SIZES = {"vehicle": (2.0, 4.6, 1.7), "pedestrian": (0.8, 0.9, 1.8), "cyclist": (0.7, 1.8, 1.7)}


def quat(yaw: float) -> list[float]:
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def gen_case(rng: random.Random, idx: int) -> dict:
    """One random case: GT and prediction results dicts plus evaluator options."""
    kind = rng.choice(["random", "random", "random", "grid", "ties", "dense"])
    n_samples = rng.choice([0, 1, 2, 3, 5, 8, 12, 20]) if idx > 0 else 0
    # Per class: normal, no GT, no predictions, or nothing at all.
    mode = {c: rng.choices(["normal", "no_gt", "no_pred", "none"], [6, 1, 1, 0.5])[0] for c in nds_devkit.CLASSES}
    p_detect = rng.uniform(0.3, 1.0)
    sigma = rng.choice([0.05, 0.2, 0.5, 1.0, 2.0])
    p_dup = rng.choice([0.0, 0.1, 0.3])
    n_fp = rng.choice([0, 1, 3, 6])
    p_flip = rng.choice([0.0, 0.1])
    p_zero_score = rng.choice([0.0, 0.0, 0.05])
    max_r = rng.choice([40.0, 70.0, 95.0])
    score_levels = [0.1, 0.3, 0.5, 0.7, 0.9]

    def score():
        if rng.random() < p_zero_score:
            return 0.0
        if kind == "ties":
            return rng.choice(score_levels)
        return rng.random()

    def rand_xy():
        r = math.sqrt(rng.random()) * max_r
        a = rng.uniform(-math.pi, math.pi)
        return r * math.cos(a), r * math.sin(a)

    gt_res, pred_res = {}, {}
    for s in range(n_samples):
        token = f"case{idx}_s{s:03d}"
        g, p = [], []
        empty = rng.random() < 0.15
        for c in nds_devkit.CLASSES:
            if empty or mode[c] == "none":
                continue
            n = rng.randint(0, 6 if kind != "dense" else 15)
            for k in range(n):
                w, l, h = (v * rng.uniform(0.8, 1.2) for v in SIZES[c])
                if kind == "grid":
                    x, y = 8.0 * rng.randint(-8, 8), 8.0 * rng.randint(-8, 8)
                elif kind == "dense":
                    x, y = rng.uniform(5, 15), rng.uniform(-5, 5)
                else:
                    x, y = rand_xy()
                yaw = rng.uniform(-math.pi, math.pi)
                gbox = {"translation": [x, y, rng.uniform(0, 2)], "size": [w, l, h], "rotation": quat(yaw),
                        "detection_name": c}
                u = rng.random()
                if u < 0.1:
                    gbox["num_pts"] = 0
                elif u < 0.8:
                    gbox["num_pts"] = rng.randint(1, 200)
                if mode[c] != "no_gt":
                    g.append(gbox)
                if mode[c] == "no_pred" or rng.random() > p_detect:
                    continue
                copies = 1 + (rng.random() < p_dup) + (rng.random() < p_dup)
                for _ in range(copies):
                    if kind == "grid":
                        dx, dy = rng.choice([(0.5, 0), (-1.0, 0), (0, 2.0), (4.0, 0), (0.25, 0), (0, -1.5), (3.0, 0),
                                             (0.0, 0.0)])
                    else:
                        dx, dy = rng.gauss(0, sigma), rng.gauss(0, sigma)
                    pyaw = yaw + rng.gauss(0, 0.2) + (math.pi if rng.random() < p_flip else 0.0)
                    p.append({"translation": [x + dx, y + dy, gbox["translation"][2] + rng.gauss(0, 0.2)],
                              "size": [w * rng.uniform(0.7, 1.3), l * rng.uniform(0.7, 1.3), h * rng.uniform(0.8, 1.2)],
                              "rotation": quat(pyaw), "detection_name": c, "detection_score": score()})
            if kind == "grid" and mode[c] == "normal" and rng.random() < 0.5:
                # Two GT equidistant from one prediction: the first in the GT list must win.
                x0 = 8.0 * rng.randint(-8, 8) + 4.0
                for sx in (1.0, -1.0):
                    g.append({"translation": [x0 + sx, 60.0, 0.5], "size": list(SIZES[c]), "rotation": quat(0.1 * sx),
                              "detection_name": c, "num_pts": 5})
                p.append({"translation": [x0, 60.0, 0.5], "size": list(SIZES[c]), "rotation": quat(0.0),
                          "detection_name": c, "detection_score": score()})
        if not empty:
            for _ in range(rng.randint(0, n_fp)):
                c = rng.choice(nds_devkit.CLASSES)
                if mode[c] in ("no_pred", "none"):
                    continue
                x, y = rand_xy()
                p.append({"translation": [x, y, 1.0], "size": list(SIZES[c]), "rotation": quat(rng.uniform(-3, 3)),
                          "detection_name": c, "detection_score": score() * 0.6})
        rng.shuffle(p)
        gt_res[token] = g
        if rng.random() < 0.9 or not p:
            if rng.random() < 0.9 or not p:
                pred_res[token] = p
    # Prediction file order differs from GT order (the devkit follows the prediction file).
    items = list(pred_res.items())
    rng.shuffle(items)
    pred_res = dict(items)

    range_spec = rng.choice(["75", "75", "vehicle=50,pedestrian=40,cyclist=40", "35", "vehicle=90,pedestrian=60"])
    class_range = {c: 75.0 for c in nds_devkit.CLASSES}
    if "=" in range_spec:
        for part in range_spec.split(","):
            k, v = part.split("=")
            class_range[k] = float(v)
    else:
        class_range = {c: float(range_spec) for c in nds_devkit.CLASSES}
    min_num_pts = rng.choice([1, 1, 0, 20])
    use_rig = rng.random() < 0.25
    return {
        "gt": {"meta": {"case": idx, "kind": kind}, "results": gt_res},
        "pred": {"meta": {"use_camera": True}, "results": pred_res},
        "range_spec": range_spec,
        "class_range": class_range,
        "min_num_pts": min_num_pts,
        "rig": WAYMO_RIG if use_rig else None,
    }


def compare(prefix: str, ours: dict, ref: dict, report: list) -> None:
    keys = ["map", "mate", "mase", "maoe", "nds_star"]
    for k in keys:
        report.append((f"{prefix}{k}", ours[k], ref[k]))
    for c in nds_devkit.CLASSES:
        o, r = ours["per_class"][c], ref["per_class"][c]
        for k in ("ap", "ate", "ase", "aoe", "num_gt", "num_pred"):
            report.append((f"{prefix}{c}.{k}", o[k], r[k]))
        for th in ("0.5", "1.0", "2.0", "4.0"):
            report.append((f"{prefix}{c}.ap@{th}", o["ap_by_threshold"][th], r["ap_by_threshold"][th]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=300)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--verbose", action="store_true")
    args = ap.parse_args()

    dk = nds_devkit.import_devkit()
    cmd = nds_devkit.evaluator_command()
    print(f"devkit import: {dk.mode}; evaluator: {' '.join(cmd)}")
    rng = random.Random(args.seed)
    passed = failed = 0
    exact = 0
    max_diff = 0.0
    n_boxes = 0
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for idx in range(args.cases):
            case = gen_case(rng, idx)
            gt_path, pred_path, rig_path = tmp / "gt.json", tmp / "pred.json", tmp / "rig.json"
            gt_path.write_text(json.dumps(case["gt"]))
            pred_path.write_text(json.dumps(case["pred"]))
            extra = ["--range", case["range_spec"], "--min-num-pts", str(case["min_num_pts"])]
            if case["rig"] is not None:
                rig_path.write_text(json.dumps(case["rig"]))
                extra += ["--rig", str(rig_path)]
            n_boxes += sum(len(v) for v in case["gt"]["results"].values())
            n_boxes += sum(len(v) for v in case["pred"]["results"].values())
            ours = nds_devkit.run_ours(cmd, gt_path, pred_path, extra)
            cams = case["rig"]["cameras"] if case["rig"] else None
            rows: list = []
            ref = nds_devkit.devkit_terms(dk, case["gt"], case["pred"], case["class_range"], case["min_num_pts"],
                                          cams, None)
            compare("", ours, ref, rows)
            for band in nds_devkit.BANDS:
                ref_b = nds_devkit.devkit_terms(dk, case["gt"], case["pred"], case["class_range"],
                                                case["min_num_pts"], cams, band)
                compare(f"band {band[0]}: ", ours["distance_bands"][band[0]], ref_b, rows)
            bad = []
            for name, o, r in rows:
                d = abs(float(o) - float(r))
                max_diff = max(max_diff, d)
                exact += o == r
                if d <= TOL and not (isinstance(r, int) and o != r):
                    passed += 1
                else:
                    failed += 1
                    bad.append((name, o, r))
            if bad:
                print(f"case {idx} ({case['gt']['meta']['kind']}, range {case['range_spec']}, "
                      f"min_num_pts {case['min_num_pts']}, rig {case['rig'] is not None}): {len(bad)} disagreements")
                for name, o, r in bad[:10]:
                    print(f"    {name}: ours {o!r} devkit {r!r}")
            elif args.verbose:
                print(f"case {idx}: ok ({len(rows)} terms)")
    print(f"{args.cases} cases, {n_boxes} boxes; max |difference| {max_diff:.3g}; "
          f"{exact} of {passed + failed} terms bit-identical")
    print(f"{passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
