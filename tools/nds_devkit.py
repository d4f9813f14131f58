"""Shared helpers of tools/nds_check.py and tools/nds_bench.py: import the nuScenes devkit's
detection functions, run ringaug's evaluator, and compute every NDS* term with the devkit.

Installs nothing. The devkit is `nuscenes-devkit==1.2.0` from PyPI; see
tools/requirements-eval.txt for the minimal pip set.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import subprocess
import sys
import types
from pathlib import Path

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
            raise SystemExit("nuscenes-devkit is not installed: pip install -r tools/requirements-eval.txt")
        pkg = types.ModuleType("nuscenes")
        pkg.__path__ = list(spec.submodule_search_locations)
        sys.modules["nuscenes"] = pkg
        import nuscenes.utils  # noqa: F401  (an empty package __init__)

        stub = types.ModuleType("nuscenes.utils.data_classes")
        stub.Box = object
        sys.modules["nuscenes.utils.data_classes"] = stub
    from nuscenes.eval.common.data_classes import EvalBoxes
    from nuscenes.eval.common.utils import center_distance
    from nuscenes.eval.detection.algo import accumulate, calc_ap, calc_tp
    from nuscenes.eval.detection.data_classes import DetectionBox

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

    `RINGAUG_BIN`: path of the `ringaug` binary (runs `ringaug eval`). `NDS_EVAL_BIN`: path of the
    eval crate's `nds_eval` example binary. Otherwise the example is built with
    `cargo build --release -p ringaug-eval --example nds_eval` and its path taken from cargo.
    """
    if os.environ.get("RINGAUG_BIN"):
        return [os.environ["RINGAUG_BIN"], "eval"]
    if os.environ.get("NDS_EVAL_BIN"):
        return [os.environ["NDS_EVAL_BIN"]]
    out = subprocess.run(
        ["cargo", "build", "--release", "-p", "ringaug-eval", "--example", "nds_eval", "--message-format=json"],
        cwd=REPO,
        check=True,
        stdout=subprocess.PIPE,
    ).stdout.decode()
    for line in out.splitlines():
        try:
            msg = json.loads(line)
        except ValueError:
            continue
        if msg.get("reason") == "compiler-artifact" and msg.get("target", {}).get("name") == "nds_eval":
            if msg.get("executable"):
                return [msg["executable"]]
    raise SystemExit("could not find the nds_eval example binary in cargo's output")


def run_ours(cmd: list[str], gt_path: Path, pred_path: Path, extra: list[str]) -> dict:
    res = subprocess.run(
        cmd + ["--gt", str(gt_path), "--pred", str(pred_path), "--json"] + extra,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    if res.returncode != 0:
        raise RuntimeError(f"evaluator failed ({res.returncode}): {res.stderr.decode()}")
    return json.loads(res.stdout)


def ego_dist(translation) -> float:
    """The devkit's EvalBox.ego_dist for a vehicle-frame box (ego_translation = translation)."""
    import numpy as np

    return float(np.sqrt(np.sum(np.array(translation[:2]) ** 2)))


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
