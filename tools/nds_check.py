#!/usr/bin/env python3
"""Agreement of `ringaug eval` with the nuScenes devkit, term by term.

Generates many seeded cases in memory (jittered GT, misses, false positives, duplicates, tied
scores, scores of 0, exact-threshold and equidistant geometry, a class without GT, a class without
predictions, empty samples, samples absent from the predictions, shuffled sample order, boxes
beyond the range, GT with zero points, a camera rig), writes GT/prediction JSON to a temporary
folder, runs our evaluator on it, runs the devkit's own `accumulate`, `calc_ap` and `calc_tp` on
the same boxes built as `DetectionBox` / `EvalBoxes`, and compares every term (overall and per
distance band: mAP, mATE, mASE, mAOE, NDS*, and per class AP, AP at each threshold, ATE, ASE, AOE,
plus the GT/prediction counts exactly) within 1e-9. It also reports how many terms are
bit-identical (all but some AOE terms, usually: numpy's arctan2 is its own SIMD code).

Exit status 0 when all agree. The last line is `N passed, M failed` with N + M the number of
compared terms.

    pip install -r tools/requirements-eval.txt && pip install --no-deps nuscenes-devkit==1.2.0
    python3 tools/nds_check.py [--cases 300] [--seed 1]

Our evaluator: `RINGAUG_BIN=/path/to/ringaug` (runs `ringaug eval`), or by default the `ringaug`
binary built with cargo.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import random
import subprocess
import sys
import tempfile
import types
from pathlib import Path

# ---- The devkit side and our evaluator (also used by tools/nds_bench.py) ----

REPO = Path(__file__).resolve().parent.parent

# Our class names -> the devkit's (its DetectionBox only accepts its ten classes).
DEVKIT_NAME = {"vehicle": "car", "pedestrian": "pedestrian", "cyclist": "bicycle"}
CLASSES = ["vehicle", "pedestrian", "cyclist"]
DIST_THS = [0.5, 1.0, 2.0, 4.0]
DIST_TH_TP = 2.0
MIN_RECALL = 0.1
MIN_PRECISION = 0.1
BANDS = [("0-30", 0.0, 30.0), ("30-50", 30.0, 50.0), ("50-inf", 50.0, math.inf)]


def import_devkit():
    """Returns the devkit module objects used here, and how they were imported.

    With the full dependency set installed (`pip install nuscenes-devkit==1.2.0`) the normal import
    works. With the minimal set (`--no-deps nuscenes-devkit` plus numpy and pyquaternion) the
    package `__init__` (which imports cv2, matplotlib, sklearn, ... for the dataset browser) and
    `nuscenes.utils.data_classes` (imported by `eval.common.utils` only for a type used by
    `boxes_to_sensor`) cannot be imported; they are replaced by empty stand-ins. The detection
    files themselves (`eval/detection/algo.py`, `eval/detection/data_classes.py`,
    `eval/common/utils.py`, `eval/common/data_classes.py`) are the devkit's, unchanged.
    """
    mode = "full"
    try:
        import nuscenes.eval.detection.algo  # noqa: F401
    except ImportError:
        mode = "minimal (package __init__ and nuscenes.utils.data_classes stubbed)"
        for name in list(sys.modules):
            if name == "nuscenes" or name.startswith("nuscenes."):
                del sys.modules[name]
        spec = importlib.util.find_spec("nuscenes")
        if spec is None or not spec.submodule_search_locations:
            raise SystemExit(
                "nuscenes-devkit is not installed: "
                "pip install -r tools/requirements-eval.txt && pip install --no-deps nuscenes-devkit==1.2.0"
            )
        pkg = types.ModuleType("nuscenes")
        pkg.__path__ = list(spec.submodule_search_locations)
        sys.modules["nuscenes"] = pkg
        import nuscenes.utils  # noqa: F401  (an empty package __init__)

        stub = types.ModuleType("nuscenes.utils.data_classes")
        stub.Box = object
        sys.modules["nuscenes.utils.data_classes"] = stub
    try:
        from nuscenes.eval.common.data_classes import EvalBoxes
        from nuscenes.eval.common.utils import center_distance
        from nuscenes.eval.detection.algo import accumulate, calc_ap, calc_tp
        from nuscenes.eval.detection.data_classes import DetectionBox
    except ImportError as e:
        raise SystemExit(
            f"cannot import the devkit's detection functions ({e}); install them with\n"
            "    pip install -r tools/requirements-eval.txt && pip install --no-deps nuscenes-devkit==1.2.0"
        ) from e

    return types.SimpleNamespace(
        accumulate=accumulate,
        calc_ap=calc_ap,
        calc_tp=calc_tp,
        DetectionBox=DetectionBox,
        EvalBoxes=EvalBoxes,
        center_distance=center_distance,
        mode=mode,
    )


def evaluator_command() -> list[str]:
    """The command that runs ringaug's evaluator (arguments of `ringaug eval` follow it).

    `RINGAUG_BIN`: path of the `ringaug` binary. Otherwise it is built with
    `cargo build --release -p ringaug` and its path taken from cargo.
    """
    if os.environ.get("RINGAUG_BIN"):
        return [os.environ["RINGAUG_BIN"], "eval"]
    out = subprocess.run(
        ["cargo", "build", "--release", "-p", "ringaug", "--bin", "ringaug", "--message-format=json"],
        cwd=REPO,
        check=True,
        stdout=subprocess.PIPE,
    ).stdout.decode()
    for line in out.splitlines():
        try:
            msg = json.loads(line)
        except ValueError:
            continue
        if msg.get("reason") == "compiler-artifact" and msg.get("target", {}).get("name") == "ringaug":
            if msg.get("executable"):
                return [msg["executable"], "eval"]
    raise SystemExit("could not find the ringaug binary in cargo's output")


def run_ours(cmd: list[str], gt_path: Path, pred_path: Path, extra: list[str]) -> dict:
    res = subprocess.run(
        cmd + ["--gt", str(gt_path), "--pred", str(pred_path), "--json"] + extra,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    if res.returncode != 0:
        raise RuntimeError(f"evaluator failed ({res.returncode}): {res.stderr.decode()}")
    return json.loads(res.stdout)


def azimuth_sees(cameras, t) -> bool:
    """Same rule as ringaug_eval::AzimuthFov (floored modulo, borders included)."""
    az = math.atan2(t[1], t[0])
    for cam in cameras:
        d = (az - math.radians(cam["yaw_deg"]) + math.pi) % (2 * math.pi) - math.pi
        if abs(d) <= math.radians(cam["hfov_deg"] / 2.0):
            return True
    return False


def devkit_terms(dk, gt: dict, pred: dict, class_range: dict, min_num_pts: int, cameras, band) -> dict:
    """Every NDS* term, computed with the devkit's functions on boxes built in memory.

    `gt` / `pred` are results-format dicts (samples in file order). Filtering replicates the
    devkit's `filter_eval_boxes` (range on ego_dist, strict; GT with num_pts 0 dropped) plus our
    points threshold, camera filter on GT centres and the band.
    """
    import numpy as np

    lo, hi = (band[1], band[2]) if band else (0.0, math.inf)

    def make(token, b, is_gt):
        return dk.DetectionBox(
            sample_token=token,
            translation=tuple(b["translation"]),
            size=tuple(b["size"]),
            rotation=tuple(b["rotation"]),
            velocity=(0.0, 0.0),
            ego_translation=tuple(b["translation"]),
            num_pts=int(b["num_pts"]) if (is_gt and b.get("num_pts") is not None) else -1,
            detection_name=DEVKIT_NAME[b["detection_name"]],
            detection_score=-1.0 if is_gt else float(b["detection_score"]),
            attribute_name="",
        )

    def keep(box, name, is_gt):
        d = box.ego_dist
        if not d < class_range[name]:
            return False
        if not (lo <= d < hi):
            return False
        if is_gt:
            if min_num_pts > 0 and box.num_pts != -1 and box.num_pts < min_num_pts:
                return False
            if cameras is not None and not azimuth_sees(cameras, box.translation):
                return False
        return True

    gt_eb, pred_eb = dk.EvalBoxes(), dk.EvalBoxes()
    for token, boxes in gt["results"].items():
        made = [(make(token, b, True), b["detection_name"]) for b in boxes]
        gt_eb.add_boxes(token, [bx for bx, n in made if keep(bx, n, True)])
    for token, boxes in pred["results"].items():
        made = [(make(token, b, False), b["detection_name"]) for b in boxes]
        pred_eb.add_boxes(token, [bx for bx, n in made if keep(bx, n, False)])

    per_class = {}
    for c in CLASSES:
        name = DEVKIT_NAME[c]
        mds = {th: dk.accumulate(gt_eb, pred_eb, name, dk.center_distance, th) for th in DIST_THS}
        aps = [dk.calc_ap(mds[th], MIN_RECALL, MIN_PRECISION) for th in DIST_THS]
        md = mds[DIST_TH_TP]
        per_class[c] = {
            "ap": float(np.mean(aps)),
            "ap_by_threshold": {f"{th:.1f}": ap for th, ap in zip(DIST_THS, aps)},
            "ate": dk.calc_tp(md, MIN_RECALL, "trans_err"),
            "ase": dk.calc_tp(md, MIN_RECALL, "scale_err"),
            "aoe": dk.calc_tp(md, MIN_RECALL, "orient_err"),
            "num_gt": len([b for b in gt_eb.all if b.detection_name == name]),
            "num_pred": len([b for b in pred_eb.all if b.detection_name == name]),
        }
    # The devkit's DetectionMetrics combination, with NDS*'s weights (3 for mAP, three TP terms).
    mean_ap = float(np.mean([per_class[c]["ap"] for c in CLASSES]))
    tp = {k: float(np.nanmean([per_class[c][k] for c in CLASSES])) for k in ("ate", "ase", "aoe")}
    tp_scores = [max(0.0, 1.0 - tp[k]) for k in ("ate", "ase", "aoe")]
    nds_star = (3 * mean_ap + np.sum(tp_scores)) / 6.0
    return {
        "map": mean_ap,
        "mate": tp["ate"],
        "mase": tp["ase"],
        "maoe": tp["aoe"],
        "nds_star": float(nds_star),
        "per_class": per_class,
    }


# ---- The generated cases ----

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
    mode = {c: rng.choices(["normal", "no_gt", "no_pred", "none"], [6, 1, 1, 0.5])[0] for c in CLASSES}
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
        for c in CLASSES:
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
                c = rng.choice(CLASSES)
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
    class_range = {c: 75.0 for c in CLASSES}
    if "=" in range_spec:
        for part in range_spec.split(","):
            k, v = part.split("=")
            class_range[k] = float(v)
    else:
        class_range = {c: float(range_spec) for c in CLASSES}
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
    for c in CLASSES:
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

    dk = import_devkit()
    cmd = evaluator_command()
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
            ours = run_ours(cmd, gt_path, pred_path, extra)
            cams = case["rig"]["cameras"] if case["rig"] else None
            rows: list = []
            ref = devkit_terms(dk, case["gt"], case["pred"], case["class_range"], case["min_num_pts"],
                                          cams, None)
            compare("", ours, ref, rows)
            for band in BANDS:
                ref_b = devkit_terms(dk, case["gt"], case["pred"], case["class_range"],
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
