#!/usr/bin/env python3
"""ringaug's exports as mmdetection3d 1.4.0 reads them, checked with mmdet3d's own code.

Run with the Python of the mmdet3d venv (`tools/setup-mmdet3d-venv` prints its path):

    VENV=$(tools/setup-mmdet3d-venv)
    $VENV/bin/python tools/mmdet3d_check.py --epochs DIR_EPOCHS --val DIR_VAL --bin target/release/ringaug
    $VENV/bin/python tools/mmdet3d_check.py --checks e --train-db DB --train-info DIR_TRAIN

DIR_EPOCHS is what `ringaug epochs --epochs 2 --ids ...` wrote, DIR_VAL what `ringaug export --split
val ...` wrote (docs/formats.md). The checks, each runnable alone with `--checks`:

  a  the train set through configs/mmdet3d/petr_waymo_ringaug.py: WaymoDataset built by mmdet3d
     from `infos/all_epochs.json`, every sample through the config's train pipeline: `img` is
     (5, 3, H, W) with H, W multiples of 32 and equal to the infos' height/width, each view equal
     to its JPEG decoded by cv2; per view lidar2img = cam2img · lidar2cam (4×4, rel. 1e-9) and the
     metainfo's cam2img / lidar2cam lists equal the info's; gt_bboxes_3d a LiDARInstance3DBoxes
     (N, 7) equal to the info's bbox_3d (float32) after the pipeline's range/class filters, labels
     equal; the config's data preprocessor turns the sample into a (1, 5, 3, H, W) float batch;
     all_epochs.json is the concatenation of the epoch_NNN.json files.
  b  the ids PNGs of the train set: every pixel of object k lies inside the convex hull of its
     box's 8 corners (mmdet3d's `LiDARInstance3DBoxes.corners`) projected by that view's
     lidar2img, boxes clipped at the near plane z = 0.1 m. Overall share inside >= 0.99.
  c  the val set through the config's test pipeline (shapes as in a, context_name / timestamp in
     the metainfo); a perfect detector's predictions dumped by mmengine's DumpResults (the
     config's test_evaluator, fed the dataset's own data samples the way PETR.predict fills
     them) -> `ringaug export-preds` -> `ringaug eval`: mAP 1, mATE = mASE = mAOE = 0, NDS* 1
     (float64 boxes: exact within 1e-9; float32 boxes, PETR's dtype, within 1e-5).
  d  a jittered copy of the perfect predictions (seeded: centre ±0.3 m, size ×(1±0.1), yaw
     ±0.2 rad, random scores, 10% dropped, a few false positives) as a JSON dump ->
     `ringaug export-preds` -> `ringaug eval`, every term (overall and per distance band)
     against the nuScenes devkit on the same two files (tools/nds_check.py), within 1e-9.

  e  on-line augmentation (run only when asked: `--checks a,b,c,d,e`; about 15 s on 2 cores), given
     `--train-db DB --train-info DIR_TRAIN` (what `ringaug export --split train --db DB --out
     DIR_TRAIN` wrote): the train set of configs/mmdet3d/petr_waymo_ringaug_online.py (its
     RingAugTransform in place of the loaders, RingAugEpochHook, ringaug.mmdet3d imported, an
     epoch-based loop, fork) built by mmdet3d, every frame through its pipeline to Pack3DDetInputs
     for epochs 0 and 1 (the hook's before_train_epoch and the sampler's set_epoch called as the
     runner calls them), in mmengine's DataLoader with 0 workers and with 2 persistent workers
     (the same two processes in both epochs), each packed sample against `Augmenter.sample` of its
     (context_name, timestamp) key and that epoch: images equal (BGR, uint8), cam2img / lidar2cam /
     lidar2img / ori_cam2img lists of five equal and lidar2img = cam2img · lidar2cam, img_shape =
     ori_shape = pad_shape, boxes (float32) and labels equal after the class mapping and the
     range/class filters; the epochs must give different samples (else nothing is shown); a frame
     missing from the database raises a KeyError naming it; classes=['Pedestrian', 'Car'] maps
     and drops. ringaug's Python files are taken from this tree (crates/python/python) over the
     installed native module.

  m  the paper's Waymo-Mono setting (run only when asked), given `--mono-epochs DIR --mono-val DIR`
     (what `ringaug epochs --cameras FRONT --ids` and `ringaug export --cameras FRONT` wrote): the
     one-view infos through mmdet3d's monocular loading, WaymoDataset with
     load_type='fov_image_based', default_cam_key='CAM_FRONT', box_type_3d='Camera' and the
     pipeline of its FCOS3D / PGD Waymo configs (LoadImageFromFileMono3D, LoadAnnotations3D with 2D
     boxes and depths, Pack3DDetInputs): images equal to the JPEGs; the camera boxes converted back
     by mmdet3d's Box3DMode (correct_yaw) equal to the frame's LiDAR-frame instances within 1e-4
     (mmdet3d's boxes are float32);
     centers_2d and depths within 0.01 px / m of the gravity centres projected by points_cam2img; every object
     with ids pixels in the view is a cam_instance, and the 2D boxes enclose >= 99% of those pixels;
     the FRONT-only validation export loads in test mode.

Exit status 0 only when every check run passes; the last lines are one summary line per check.

`--make-fixture DIR` writes a small hand-made DIR/epochs and DIR/val in the same formats (five
generated JPEGs per sample, ids PNGs, infos, gt_nuscenes.json, rig.json) for testing this script
without the ringaug binary (checks a, b and the dataset part of c).
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import importlib.util
import json
import math
import os
import pickle
import random
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / "configs" / "mmdet3d" / "petr_waymo_ringaug.py"
ONLINE_CONFIG = REPO / "configs" / "mmdet3d" / "petr_waymo_ringaug_online.py"
PY_SRC = REPO / "crates" / "python" / "python" / "ringaug"  # the package's Python files
CAMS = ["CAM_FRONT", "CAM_FRONT_LEFT", "CAM_FRONT_RIGHT", "CAM_SIDE_LEFT", "CAM_SIDE_RIGHT"]
NEAR = 0.1  # m: boxes are clipped at this depth before projection
MIN_SHARE = 0.99  # of all id pixels inside their box's projection
REL_TOL = 1e-9
EVAL_TOL = 1e-9
F32_TOL = 1e-5  # m / rad / share: float32 boxes against float64 truth
OUR_CLASSES = ["vehicle", "pedestrian", "cyclist"]  # ringaug eval / nds_check names


# ---------------------------------------------------------------------------------------------
# Small helpers
# ---------------------------------------------------------------------------------------------


class Check:
    """Collects the failures of one check and prints its summary line."""

    def __init__(self, name: str):
        self.name = name
        self.errors: list[str] = []
        self.notes: list[str] = []
        self.summary = ""
        self.t0 = time.time()

    def fail(self, msg: str, limit: int = 20) -> None:
        self.errors.append(msg)
        if len(self.errors) <= limit:
            print(f"  FAIL [{self.name}] {msg}")
        elif len(self.errors) == limit + 1:
            print(f"  FAIL [{self.name}] ... (more failures not printed)")

    @property
    def ok(self) -> bool:
        return not self.errors

    def line(self) -> str:
        status = "PASS" if self.ok else f"FAIL ({len(self.errors)} failures)"
        return f"check {self.name}: {status}: {self.summary} [{time.time() - self.t0:.1f} s]"


def load_json(path: Path):
    with open(path) as f:
        return json.load(f)


def rel_diff(a: np.ndarray, b: np.ndarray) -> float:
    scale = max(float(np.max(np.abs(b))), 1e-300)
    return float(np.max(np.abs(a - b))) / scale


def fmt(v, spec: str = ".4f") -> str:
    return "null" if v is None else format(v, spec)


def wrap_angle(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def quiet_mmengine() -> None:
    """Dataset construction logs tables through mmengine's current logger; keep them out."""
    from mmengine.logging import MMLogger

    MMLogger.get_instance("mmdet3d_check", log_level="WARNING")


def load_config(options: dict | None = None, path: Path = CONFIG):
    from mmengine import Config

    # projects/PETR is not part of the mmdet3d package: don't import custom_imports.
    cfg = Config.fromfile(str(path), import_custom_modules=False)
    if options:
        cfg.merge_from_dict(options)  # what tools/train.py --cfg-options does
    return cfg


def build_dataset(cfg, loader_key: str, root: Path, ann_file: str):
    from mmdet3d.registry import DATASETS
    from mmdet3d.utils import register_all_modules

    register_all_modules()
    ds_cfg = copy.deepcopy(cfg[loader_key].dataset)
    ds_cfg.data_root = str(root).rstrip("/") + "/"
    ds_cfg.ann_file = ann_file
    return DATASETS.build(ds_cfg)


def build_preprocessor(cfg):
    from mmdet3d.registry import MODELS

    return MODELS.build(copy.deepcopy(cfg.model.data_preprocessor))


# ---------------------------------------------------------------------------------------------
# (a), and the shape part of (c): one sample through the dataset
# ---------------------------------------------------------------------------------------------


def check_views(chk: Check, where: str, root: Path, s: dict, out: dict, pre, cfg) -> tuple[int, int] | None:
    """Image tensor, matrices, metainfo and preprocessor of one packed sample."""
    import cv2
    import torch
    from mmengine.dataset import pseudo_collate

    if list(s["images"].keys()) != CAMS:
        chk.fail(f"{where}: images keys {list(s['images'].keys())}, expected {CAMS} in this order")
        if set(s["images"]) != set(CAMS):
            return None
    img = out["inputs"].get("img")
    if not isinstance(img, torch.Tensor) or img.dim() != 4 or tuple(img.shape[:2]) != (5, 3):
        chk.fail(f"{where}: inputs['img'] is {type(img).__name__} {getattr(img, 'shape', None)}, expected (5, 3, H, W)")
        return None
    h, w = int(img.shape[2]), int(img.shape[3])
    if h % 32 or w % 32:
        chk.fail(f"{where}: image {h}x{w} is not a multiple of 32")
    meta = out["data_samples"].metainfo
    for key in ("cam2img", "lidar2cam"):
        if not isinstance(meta.get(key), list) or len(meta[key]) != 5:
            chk.fail(f"{where}: metainfo {key} is not a list of 5 ({type(meta.get(key)).__name__})")
            return h, w
    if tuple(meta.get("img_shape", ())) != (h, w):
        chk.fail(f"{where}: metainfo img_shape {meta.get('img_shape')} != ({h}, {w})")
    if meta.get("num_views") != 5:
        chk.fail(f"{where}: metainfo num_views {meta.get('num_views')}")
    for k, cam in enumerate(CAMS):
        v = s["images"][cam]
        if (v.get("height"), v.get("width")) != (h, w):
            chk.fail(f"{where} {cam}: info height/width {v.get('height')}x{v.get('width')} != image {h}x{w}")
        mats = {}
        for key in ("cam2img", "lidar2cam", "lidar2img"):
            m = np.asarray(v.get(key), dtype=np.float64)
            if m.shape != (4, 4):
                chk.fail(f"{where} {cam}: {key} has shape {m.shape}, expected 4x4")
                break
            mats[key] = m
        else:
            for key in ("cam2img", "lidar2cam", "lidar2img"):
                if not np.array_equal(mats[key][3], [0, 0, 0, 1]):
                    chk.fail(f"{where} {cam}: {key} last row {mats[key][3].tolist()} != (0, 0, 0, 1)")
            d = rel_diff(mats["lidar2img"], mats["cam2img"] @ mats["lidar2cam"])
            if not d <= REL_TOL:
                chk.fail(f"{where} {cam}: lidar2img != cam2img @ lidar2cam (rel. {d:.3g})")
            for key in ("cam2img", "lidar2cam"):
                if not np.array_equal(np.asarray(meta[key][k], dtype=np.float64), mats[key]):
                    chk.fail(f"{where} {cam}: metainfo {key}[{k}] differs from the info's")
            if k == 0 and "lidar2img" in meta:
                # The packed top-level lidar2img is CAM_FRONT's (Det3DDataset.parse_data_info).
                if not np.array_equal(np.asarray(meta["lidar2img"], dtype=np.float64), mats["lidar2img"]):
                    chk.fail(f"{where}: metainfo lidar2img is not CAM_FRONT's")
        # The view's pixels are the JPEG's, decoded as mmcv does (cv2, BGR, unchanged).
        path = root / v["img_path"]
        ref = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if ref is None:
            chk.fail(f"{where} {cam}: cannot read {path}")
        elif ref.shape != (h, w, 3) or not np.array_equal(img[k].permute(1, 2, 0).numpy(), ref):
            chk.fail(f"{where} {cam}: view {k} is not the pixels of {v['img_path']} (shape {ref.shape})")
    # The config's data preprocessor: a (1, 5, 3, H, W) float batch, normalised, no padding.
    batch = pre(pseudo_collate([out]), training=False)
    imgs = batch["inputs"].get("imgs")
    if imgs is None or tuple(imgs.shape) != (1, 5, 3, h, w) or imgs.dtype != torch.float32:
        chk.fail(f"{where}: preprocessor gave {None if imgs is None else (tuple(imgs.shape), imgs.dtype)}")
    else:
        pm = batch["data_samples"][0].metainfo
        if tuple(pm.get("pad_shape", ())) != (h, w) or tuple(pm.get("batch_input_shape", ())) != (h, w):
            chk.fail(f"{where}: preprocessor pad_shape {pm.get('pad_shape')} batch_input_shape {pm.get('batch_input_shape')}")
        mean = torch.tensor(cfg.model.data_preprocessor.mean).view(3, 1, 1)
        std = torch.tensor(cfg.model.data_preprocessor.std).view(3, 1, 1)
        want = (img[:, :, :4, :4].float() - mean) / std
        if not torch.allclose(imgs[0, :, :, :4, :4], want, atol=1e-5):
            chk.fail(f"{where}: preprocessor normalisation is not (BGR - mean) / std")
    return h, w


def expected_gt(ds, s: dict, pc_range) -> tuple[np.ndarray, np.ndarray, int]:
    """What LoadAnnotations3D -> ObjectRangeFilter -> ObjectNameFilter should leave of the info."""
    boxes, labels = [], []
    for inst in s["instances"]:
        lab = ds.label_mapping[inst["bbox_label_3d"]]
        if lab == -1:
            continue
        boxes.append(inst["bbox_3d"])
        labels.append(lab)
    b = np.asarray(boxes, dtype=np.float32).reshape(-1, 7)
    lab = np.asarray(labels, dtype=np.int64)
    r = np.asarray(pc_range, dtype=np.float32)
    keep = (b[:, 0] > r[0]) & (b[:, 1] > r[1]) & (b[:, 0] < r[3]) & (b[:, 1] < r[4])
    keep &= (lab >= 0) & (lab < len(ds.metainfo["classes"]))
    return b[keep], lab[keep], int((~keep).sum())


def check_a(cfg, epochs: Path, max_samples: int | None, verbose: bool) -> Check:
    from mmdet3d.structures import LiDARInstance3DBoxes

    chk = Check("a (train set through the config)")
    info_path = epochs / "infos" / "all_epochs.json"
    info = load_json(info_path)
    raw = info["data_list"]
    # all_epochs.json = epoch_000.json + epoch_001.json + ..., epoch-major (option A of
    # docs/mmdet3d.md#epochs).
    parts = sorted((epochs / "infos").glob("epoch_[0-9][0-9][0-9].json"))
    if parts:
        joined, metas = [], []
        for p in parts:
            d = load_json(p)
            joined += d["data_list"]
            metas.append(d["metainfo"])
        if joined != raw:
            chk.fail(f"all_epochs.json ({len(raw)} samples) is not the concatenation of {len(parts)} epoch files ({len(joined)})")
        if any(m != info["metainfo"] for m in metas):
            chk.fail("the epoch files' metainfo differ from all_epochs.json's")
    else:
        chk.notes.append("no epoch_NNN.json beside all_epochs.json")
    for key, want in (("dataset", "waymo"), ("info_version", "mmdet3d_v1.4")):
        if info["metainfo"].get(key) != want:
            chk.fail(f"metainfo {key} = {info['metainfo'].get(key)!r}, expected {want!r}")
    if list(info["metainfo"].get("classes", [])) != list(cfg.class_names):
        chk.fail(f"metainfo classes {info['metainfo'].get('classes')} != config {cfg.class_names}")

    ds = build_dataset(cfg, "train_dataloader", epochs, "infos/all_epochs.json")
    if len(ds) != len(raw):
        chk.fail(f"dataset has {len(ds)} samples, the info file {len(raw)}")
    pre = build_preprocessor(cfg)
    n = min(len(ds), max_samples or len(ds))
    n_boxes = n_dropped = n_empty = 0
    sizes = set()
    for i in range(n):
        s = raw[i]
        where = f"sample {i} ({s.get('context_name')} {s.get('timestamp')})"
        for key in ("context_name", "timestamp", "images", "instances"):
            if key not in s:
                chk.fail(f"{where}: no {key}")
        errors_before = len(chk.errors)
        out = ds[i]
        hw = check_views(chk, where, epochs, s, out, pre, cfg)
        if hw:
            sizes.add(hw)
        gt = out["data_samples"].gt_instances_3d
        boxes = gt.get("bboxes_3d")
        labels = gt.get("labels_3d")
        want_b, want_l, dropped = expected_gt(ds, s, cfg.point_cloud_range)
        n_dropped += dropped
        if not isinstance(boxes, LiDARInstance3DBoxes):
            chk.fail(f"{where}: gt_bboxes_3d is {type(boxes).__name__}, not LiDARInstance3DBoxes")
        elif tuple(boxes.tensor.shape) != (len(want_b), 7):
            chk.fail(f"{where}: gt_bboxes_3d {tuple(boxes.tensor.shape)}, expected ({len(want_b)}, 7)")
        else:
            t = boxes.tensor.numpy()
            scale = np.maximum(1.0, np.abs(want_b[:, :6]))
            d_xyz = np.max(np.abs(t[:, :6] - want_b[:, :6]) / scale, initial=0.0)
            d_yaw = np.max(np.abs(wrap_angle(t[:, 6].astype(np.float64) - want_b[:, 6])), initial=0.0)
            if d_xyz > 1e-6 or d_yaw > 1e-5:
                chk.fail(f"{where}: gt_bboxes_3d differ from the info's bbox_3d (rel. {d_xyz:.3g}, yaw {d_yaw:.3g} rad)")
            if labels is None or not np.array_equal(labels.numpy(), want_l):
                chk.fail(f"{where}: gt_labels_3d {None if labels is None else labels.tolist()} != {want_l.tolist()}")
        n_boxes += len(want_b)
        n_empty += len(want_b) == 0
        if verbose:
            print(f"  {where}: {'ok' if len(chk.errors) == errors_before else 'FAILED'}, {len(want_b)} boxes")
    if len(sizes) > 1:
        chk.fail(f"the samples have different sizes {sorted(sizes)} (one fixed H x W is required)")
    size = next(iter(sizes)) if len(sizes) == 1 else None
    if size and size != (cfg.img_h, cfg.img_w):
        chk.notes.append(f"images are {size[0]}x{size[1]}, the config says img_h, img_w = {cfg.img_h}, {cfg.img_w}")
    chk.summary = (f"{n} of {len(raw)} samples, {n_boxes} GT boxes, images {size}, "
                   f"{n_dropped} boxes beyond point_cloud_range, {n_empty} samples without GT")
    return chk


# ---------------------------------------------------------------------------------------------
# (b) ids PNGs against the projected boxes
# ---------------------------------------------------------------------------------------------


def convex_hull(pts: np.ndarray) -> np.ndarray:
    """Counter-clockwise hull (Andrew's monotone chain) of (N, 2) points."""
    p = sorted(set(map(tuple, np.asarray(pts, dtype=np.float64).tolist())))
    if len(p) < 3:
        return np.asarray(p, dtype=np.float64).reshape(-1, 2)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for q in p:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], q) <= 0:
            lower.pop()
        lower.append(q)
    for q in reversed(p):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], q) <= 0:
            upper.pop()
        upper.append(q)
    return np.asarray(lower[:-1] + upper[:-1], dtype=np.float64)


def inside_hull(pts: np.ndarray, hull: np.ndarray) -> np.ndarray:
    """Points inside or on a counter-clockwise convex polygon."""
    if len(hull) < 3:
        return np.zeros(len(pts), dtype=bool)
    a = hull
    b = np.roll(hull, -1, axis=0)
    e = b - a
    cross = e[None, :, 0] * (pts[:, None, 1] - a[None, :, 1]) - e[None, :, 1] * (pts[:, None, 0] - a[None, :, 0])
    tol = 1e-9 * np.linalg.norm(e, axis=1)[None, :]
    return np.all(cross >= -tol, axis=1)


def distance_to_hull(pts: np.ndarray, hull: np.ndarray) -> np.ndarray:
    """Distance of each point to the polygon's boundary (for points outside: to the polygon)."""
    if len(hull) == 0:
        return np.full(len(pts), np.inf)
    if len(hull) == 1:
        return np.linalg.norm(pts - hull[0], axis=1)
    a = hull
    b = np.roll(hull, -1, axis=0)
    e = b - a
    ee = np.maximum((e * e).sum(1), 1e-300)
    t = np.clip(((pts[:, None, :] - a[None]) * e[None]).sum(2) / ee[None], 0.0, 1.0)
    nearest = a[None] + t[..., None] * e[None]
    return np.min(np.linalg.norm(pts[:, None, :] - nearest, axis=2), axis=1)


def projected_hull(corners: np.ndarray, lidar2img: np.ndarray) -> tuple[np.ndarray, bool]:
    """Image-plane convex hull of a box (its 8 corners, vehicle frame) clipped at depth NEAR.

    The depth is the third homogeneous coordinate of lidar2img (= the camera z for a cam2img
    whose third row is (0, 0, 1, 0)). Clipping a convex polytope by a plane keeps the corners in
    front and adds the crossings of its edges; crossings of the diagonals between corners lie
    inside the clipped polytope, so all corner pairs are used and no edge list is needed. A
    convex set in front of the camera projects to the hull of its projected vertices.
    """
    hom = np.c_[corners, np.ones(len(corners))] @ lidar2img.T
    wz = hom[:, 2]
    clipped = bool(np.any(wz < NEAR))
    keep = [hom[i] for i in range(len(hom)) if wz[i] >= NEAR]
    if clipped:
        for i in range(len(hom)):
            for j in range(i + 1, len(hom)):
                if (wz[i] - NEAR) * (wz[j] - NEAR) < 0:
                    t = (NEAR - wz[i]) / (wz[j] - wz[i])
                    keep.append(hom[i] + t * (hom[j] - hom[i]))
    if not keep:
        return np.zeros((0, 2)), clipped
    k = np.asarray(keep)
    return convex_hull(k[:, :2] / k[:, 2:3]), clipped


def box_corners_mmdet3d(bboxes: list) -> np.ndarray:
    """(N, 8, 3) corners by mmdet3d's own box code (LiDAR box, bottom-centre origin)."""
    import torch
    from mmdet3d.structures import LiDARInstance3DBoxes

    t = torch.tensor(np.asarray(bboxes, dtype=np.float64).reshape(-1, 7))
    boxes = LiDARInstance3DBoxes(t)  # float32, as mmdet3d stores every box
    return boxes.corners.numpy().astype(np.float64)


def check_b(epochs: Path, max_samples: int | None) -> Check:
    import cv2

    chk = Check("b (ids pixels inside the projected boxes)")
    raw = load_json(epochs / "infos" / "all_epochs.json")["data_list"]
    n = min(len(raw), max_samples or len(raw))
    total_px = total_in = 0
    worst = None  # (share, px, where)
    n_pairs = n_clipped = n_empty_hull = n_objects_seen = 0
    max_out_dist = 0.0
    views_with_ids = 0
    by_kind: dict = {}  # "inserted" / "original" (the instances' `inserted` flag) -> [px, inside]
    for i in range(n):
        s = raw[i]
        inst = s["instances"]
        corners = box_corners_mmdet3d([x["bbox_3d"] for x in inst]) if inst else np.zeros((0, 8, 3))
        s_px = s_in = 0
        s_worst = None
        seen = set()
        for cam in CAMS:
            v = s["images"][cam]
            if not v.get("ids_path"):
                continue
            views_with_ids += 1
            path = epochs / v["ids_path"]
            ids = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            where = f"sample {i} {cam}"
            if ids is None:
                chk.fail(f"{where}: cannot read {path}")
                continue
            if ids.dtype != np.uint16 or ids.ndim != 2:
                chk.fail(f"{where}: {v['ids_path']} is {ids.dtype} {ids.shape}, expected a 16-bit single-channel PNG")
                continue
            if ids.shape != (v["height"], v["width"]):
                chk.fail(f"{where}: ids {ids.shape} != image {v['height']}x{v['width']}")
            flat = ids.ravel()
            nz = np.flatnonzero(flat)
            vals = flat[nz]
            order = np.argsort(vals, kind="stable")
            nz, vals = nz[order], vals[order]
            uniq, starts = np.unique(vals, return_index=True)
            ends = np.r_[starts[1:], len(vals)]
            l2i = np.asarray(v["lidar2img"], dtype=np.float64)
            for k, a, b in zip(uniq.tolist(), starts.tolist(), ends.tolist()):
                pix = nz[a:b]
                j = k - 1
                npx = len(pix)
                if j >= len(inst):
                    chk.fail(f"{where}: id {k} but only {len(inst)} instances ({npx} px)")
                    n_in = 0
                else:
                    hull, clipped = projected_hull(corners[j], l2i)
                    n_pairs += 1
                    n_clipped += clipped
                    n_empty_hull += len(hull) < 3
                    vv, uu = np.divmod(pix, ids.shape[1])
                    pts = np.c_[uu + 0.5, vv + 0.5]  # pixel centres (docs/formats.md)
                    inside = inside_hull(pts, hull)
                    n_in = int(inside.sum())
                    if n_in < npx:
                        max_out_dist = max(max_out_dist, float(distance_to_hull(pts[~inside], hull).max()))
                    seen.add(j)
                share = n_in / npx
                label = inst[j]["bbox_label_3d"] if j < len(inst) else None
                if j < len(inst) and "inserted" in inst[j]:
                    acc = by_kind.setdefault("inserted" if inst[j]["inserted"] else "original", [0, 0])
                    acc[0] += npx
                    acc[1] += n_in
                cand = (share, npx, f"sample {i} {cam} object {j} (label {label}, {npx} px)")
                if s_worst is None or cand[:2] < s_worst[:2]:
                    s_worst = cand
                s_px += npx
                s_in += n_in
        n_objects_seen += len(seen)
        total_px += s_px
        total_in += s_in
        if s_worst and (worst is None or s_worst[:2] < worst[:2]):
            worst = s_worst
        share = s_in / s_px if s_px else float("nan")
        wtxt = f"worst {s_worst[2]}: {s_worst[0]:.4f}" if s_worst else "no object pixels"
        print(f"  sample {i}: {s_px} px checked, {share:.5f} inside, {len(seen)}/{len(inst)} objects with pixels; {wtxt}")
    if views_with_ids == 0:
        chk.fail("no view has an ids_path (write the epochs with --ids)")
    overall = total_in / total_px if total_px else float("nan")
    wtxt = f"worst object {worst[2]} share {worst[0]:.4f}" if worst else "no object pixels"
    print(f"  overall: {total_px} px checked, {overall:.5f} inside; {wtxt}; farthest outside pixel "
          f"{max_out_dist:.2f} px from its hull; {n_clipped} of {n_pairs} object-camera pairs clipped at "
          f"z = {NEAR} m ({n_empty_hull} with nothing in front)")
    if by_kind:
        print("  by kind: " + ", ".join(f"{k} objects {v[0]} px, {v[1] / v[0]:.5f} inside"
                                        for k, v in sorted(by_kind.items()) if v[0]))
    if not (total_px and overall >= MIN_SHARE):
        chk.fail(f"overall share inside {overall:.5f} < {MIN_SHARE}")
    chk.summary = (f"{n} samples, {views_with_ids} ids views, {total_px} px, {overall:.5f} inside "
                   f"(>= {MIN_SHARE}); {wtxt}; {n_clipped} pairs clipped")
    return chk


# ---------------------------------------------------------------------------------------------
# (c) and (d): the val set, predictions through ringaug export-preds and ringaug eval
# ---------------------------------------------------------------------------------------------


def run_bin(cmd: list[str], env_python: bool = False) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    if env_python:
        env["RINGAUG_PYTHON"] = sys.executable
    try:
        res = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True)
    except OSError as e:
        raise RuntimeError(f"cannot run {cmd[0]}: {e}") from e
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited {res.returncode}: {res.stderr.strip()[-2000:]}")
    return res


def export_and_eval(bin_path: str, val: Path, pred_dump: Path, out_json: Path, classes) -> dict:
    res = run_bin([bin_path, "export-preds", "--infos", str(val / "infos" / "val.json"), "--pred", str(pred_dump),
                   "--out", str(out_json), "--classes", ",".join(classes)], env_python=True)
    if res.stderr.strip():
        print(f"    export-preds: {res.stderr.strip().splitlines()[-1]}")
    res = run_bin([bin_path, "eval", "--gt", str(val / "gt_nuscenes.json"), "--pred", str(out_json),
                   "--rig", str(val / "rig.json"), "--json"])
    return json.loads(res.stdout)


def info_boxes(ds, s: dict) -> tuple[list, list]:
    boxes, labels = [], []
    for inst in s["instances"]:
        lab = ds.label_mapping[inst["bbox_label_3d"]]
        if lab != -1:
            boxes.append([float(x) for x in inst["bbox_3d"]])
            labels.append(int(lab))
    return boxes, labels


def write_dump_pickle(cfg, ds, raw, path: Path, dtype) -> None:
    """The perfect detector's predictions, dumped the way a test run of the config dumps them.

    Each of the dataset's own packed data samples gets `pred_instances_3d` as PETR.predict sets
    it (an InstanceData whose metainfo is bbox3d2result's dict) and an empty `pred_instances`;
    mmengine's Evaluator turns each into `data_sample.to_dict()` and the config's test_evaluator
    (DumpResults) pickles the list. float64 boxes keep the info's values exactly (mmdet3d itself
    stores float32, which PETR's real output is).
    """
    import torch
    from mmdet3d.registry import METRICS
    from mmdet3d.structures import LiDARInstance3DBoxes
    from mmengine.evaluator import Evaluator
    from mmengine.structures import InstanceData

    ev_cfg = copy.deepcopy(cfg.test_evaluator)
    ev_cfg.out_file_path = str(path)
    evaluator = Evaluator(METRICS.build(ev_cfg))
    for i in range(len(ds)):
        sample = ds[i]["data_samples"]
        boxes, labels = info_boxes(ds, raw[i])
        t = torch.tensor(np.asarray(boxes, dtype=np.float64).reshape(-1, 7))
        b = LiDARInstance3DBoxes(t)
        if dtype == "float64":
            b.tensor = t
        sample.pred_instances_3d = InstanceData(metainfo=dict(
            bboxes_3d=b, scores_3d=torch.ones(len(boxes)), labels_3d=torch.tensor(labels, dtype=torch.long)))
        sample.pred_instances = InstanceData()
        evaluator.process(data_samples=[sample], data_batch=None)
    evaluator.evaluate(len(ds))


def verify_dump(chk: Check, path: Path, raw: list) -> list:
    """The pickle is what the exporter expects: a list of dicts in dataset order."""
    from mmdet3d.structures import LiDARInstance3DBoxes

    with open(path, "rb") as f:
        dump = pickle.load(f)
    if not isinstance(dump, list) or len(dump) != len(raw):
        chk.fail(f"{path.name}: a {type(dump).__name__} of {len(dump) if hasattr(dump, '__len__') else '?'}, expected a list of {len(raw)}")
        return []
    for i, (r, s) in enumerate(zip(dump, raw)):
        if not isinstance(r, dict):
            chk.fail(f"{path.name}[{i}] is a {type(r).__name__}")
            continue
        if r.get("sample_idx") != i or r.get("context_name") != s["context_name"] or r.get("timestamp") != s["timestamp"]:
            chk.fail(f"{path.name}[{i}]: sample_idx/context_name/timestamp {r.get('sample_idx')}, "
                     f"{r.get('context_name')}, {r.get('timestamp')} != {i}, {s['context_name']}, {s['timestamp']}")
        p = r.get("pred_instances_3d")
        if not isinstance(p, dict) or not {"bboxes_3d", "scores_3d", "labels_3d"} <= set(p):
            chk.fail(f"{path.name}[{i}]: pred_instances_3d is {type(p).__name__} {sorted(p) if isinstance(p, dict) else ''}")
        elif not isinstance(p["bboxes_3d"], LiDARInstance3DBoxes):
            chk.fail(f"{path.name}[{i}]: bboxes_3d is a {type(p['bboxes_3d']).__name__}")
    return dump


def gt_diagnosis(val: Path, raw: list) -> str:
    gt = load_json(val / "gt_nuscenes.json")["results"]
    n_gt = sum(len(v) for v in gt.values())
    n_inst = sum(len(s["instances"]) for s in raw)
    low = sum(1 for v in gt.values() for b in v if b.get("num_pts") is not None and b["num_pts"] < 1)
    far = sum(1 for v in gt.values() for b in v if math.hypot(*b["translation"][:2]) >= 75.0)
    return (f"gt_nuscenes.json: {n_gt} boxes over {len(gt)} samples (val.json: {n_inst} instances over "
            f"{len(raw)} samples); {low} GT with num_pts < 1, {far} at >= 75 m")


def terms_rows(prefix: str, ours: dict, ref: dict, rows: list) -> None:
    for k in ("map", "mate", "mase", "maoe", "nds_star"):
        rows.append((f"{prefix}{k}", ours[k], ref[k]))
    for c in OUR_CLASSES:
        o, r = ours["per_class"][c], ref["per_class"][c]
        for k in ("ap", "ate", "ase", "aoe", "num_gt", "num_pred"):
            rows.append((f"{prefix}{c}.{k}", o[k], r[k]))
        for th in ("0.5", "1.0", "2.0", "4.0"):
            rows.append((f"{prefix}{c}.ap@{th}", o["ap_by_threshold"][th], r["ap_by_threshold"][th]))


def compare_with_devkit(chk: Check, what: str, ours: dict, gt_path: Path, pred_path: Path, rig_path: Path) -> str:
    """Every term of `ringaug eval` against the devkit (tools/nds_check.py) on the same files."""
    spec = importlib.util.spec_from_file_location("nds_check", REPO / "tools" / "nds_check.py")
    nds = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(nds)
    dk = nds.import_devkit()
    gt, pred = load_json(gt_path), load_json(pred_path)
    cams = load_json(rig_path)["cameras"]
    class_range = {c: 75.0 for c in nds.CLASSES}
    rows: list = []
    terms_rows("", ours, nds.devkit_terms(dk, gt, pred, class_range, 1, cams, None), rows)
    for band in nds.BANDS:
        ref = nds.devkit_terms(dk, gt, pred, class_range, 1, cams, band)
        terms_rows(f"band {band[0]}: ", ours["distance_bands"][band[0]], ref, rows)
    max_diff, bad = 0.0, []
    for name, o, r in rows:
        o = float("nan") if o is None else o
        if isinstance(r, int) and not isinstance(r, bool):
            if o != r:
                bad.append((name, o, r))
            continue
        o, r = float(o), float(r)
        if math.isnan(o) and math.isnan(r):
            continue
        d = abs(o - r)
        max_diff = max(max_diff, d) if not math.isnan(d) else math.inf
        if not d <= EVAL_TOL:
            bad.append((name, o, r))
    for name, o, r in bad[:20]:
        chk.fail(f"{what}: {name}: ours {o!r}, devkit {r!r}")
    return f"{len(rows) - len(bad)} of {len(rows)} terms agree with the devkit ({dk.mode}), max |diff| {max_diff:.3g}"


def check_perfect(chk: Check, ours: dict, tol: float, what: str) -> str:
    """A perfect detector: AP 1 and no TP error for every class with GT.

    A class without GT in the val set gets AP 0 and TP errors 1 by the devkit's rules, so the
    overall terms are then what those rules give (and the devkit comparison checks them).
    """
    with_gt = [c for c in OUR_CLASSES if ours["per_class"][c]["num_gt"] > 0]
    for c in with_gt:
        pc = ours["per_class"][c]
        if not abs(pc["ap"] - 1.0) <= tol:
            chk.fail(f"{what}: {c} AP {pc['ap']!r} != 1")
        for k in ("ate", "ase", "aoe"):
            if pc[k] is None or not abs(pc[k]) <= tol:
                chk.fail(f"{what}: {c} {k.upper()} {pc[k]!r} != 0")
    if len(with_gt) == len(OUR_CLASSES):
        for k, want in (("map", 1.0), ("mate", 0.0), ("mase", 0.0), ("maoe", 0.0), ("nds_star", 1.0)):
            if ours[k] is None or not abs(ours[k] - want) <= tol:
                chk.fail(f"{what}: {k} {ours[k]!r} != {want}")
    else:
        chk.notes.append(f"{what}: classes without GT in val: {sorted(set(OUR_CLASSES) - set(with_gt))} "
                         "(AP 0, TP errors 1 by the devkit's rules); overall terms checked against the devkit only")
    return (f"mAP {fmt(ours['map'], '.12g')}, mATE {fmt(ours['mate'], '.3g')}, mASE {fmt(ours['mase'], '.3g')}, "
            f"mAOE {fmt(ours['maoe'], '.3g')}, NDS* {fmt(ours['nds_star'], '.12g')} "
            f"({ours.get('num_gt_boxes')} GT, {ours.get('num_pred_boxes')} predictions)")


def check_c(cfg, val: Path, bin_path: str | None, work: Path, max_samples: int | None):
    chk = Check("c (val set, perfect detector)")
    raw = load_json(val / "infos" / "val.json")["data_list"]
    ds = build_dataset(cfg, "test_dataloader", val, "infos/val.json")
    if len(ds) != len(raw):
        chk.fail(f"dataset has {len(ds)} samples, val.json {len(raw)}")
    pre = build_preprocessor(cfg)
    n = min(len(ds), max_samples or len(ds))
    sizes = set()
    for i in range(n):
        s = raw[i]
        where = f"val sample {i} ({s.get('context_name')} {s.get('timestamp')})"
        out = ds[i]
        hw = check_views(chk, where, val, s, out, pre, cfg)
        if hw:
            sizes.add(hw)
        meta = out["data_samples"].metainfo
        for key in ("context_name", "timestamp", "sample_idx"):
            want = i if key == "sample_idx" else s.get(key)
            if meta.get(key) != want:
                chk.fail(f"{where}: metainfo {key} {meta.get(key)!r} != {want!r}")
    if len(sizes) > 1:
        chk.fail(f"val samples have different sizes {sorted(sizes)}")
    summary = [f"{n} of {len(raw)} val samples, images {sorted(sizes)}"]
    if bin_path is None:
        summary.append("export-preds / eval part NOT run (no --bin)")
        chk.summary = "; ".join(summary)
        return chk, ds, raw
    for dtype, tol in (("float64", EVAL_TOL), ("float32", F32_TOL)):
        pkl = work / ("pred_perfect.pkl" if dtype == "float64" else "pred_perfect_f32.pkl")
        write_dump_pickle(cfg, ds, raw, pkl, dtype)
        dump = verify_dump(chk, pkl, raw)
        if dtype == "float64" and dump:
            print(f"    {pkl.name}: {len(dump)} results; keys of the first: {sorted(dump[0])}; "
                  f"pred_instances_3d keys {sorted(dump[0]['pred_instances_3d'])}")
        out_json = work / ("pred.json" if dtype == "float64" else "pred_f32.json")
        try:
            ours = export_and_eval(bin_path, val, pkl, out_json, cfg.class_names)
        except RuntimeError as e:
            chk.fail(str(e))
            continue
        errors_before = len(chk.errors)
        txt = check_perfect(chk, ours, tol, f"perfect {dtype}")
        if dtype == "float64":
            txt += "; " + compare_with_devkit(chk, "perfect", ours, val / "gt_nuscenes.json", out_json, val / "rig.json")
        if len(chk.errors) > errors_before:
            print(f"    {gt_diagnosis(val, raw)}")
        print(f"    perfect detector, {dtype} boxes: {txt}")
        summary.append(f"{dtype}: {txt}")
    chk.summary = "; ".join(summary)
    return chk, ds, raw


def jitter_dump(ds, raw: list, seed: int) -> list:
    rng = random.Random(seed)
    sizes = {0: (4.5, 2.0, 1.7), 1: (0.9, 0.8, 1.8), 2: (1.8, 0.7, 1.7)}  # l, w, h by label
    out = []
    for i, s in enumerate(raw):
        boxes, labels = info_boxes(ds, s)
        b_out, s_out, l_out = [], [], []
        for b, lab in zip(boxes, labels):
            if rng.random() < 0.1:
                continue  # missed
            x, y, z, l, w, h, yaw = b
            b_out.append([x + rng.uniform(-0.3, 0.3), y + rng.uniform(-0.3, 0.3), z + rng.uniform(-0.3, 0.3),
                          l * rng.uniform(0.9, 1.1), w * rng.uniform(0.9, 1.1), h * rng.uniform(0.9, 1.1),
                          yaw + rng.uniform(-0.2, 0.2)])
            s_out.append(rng.random())
            l_out.append(lab)
        for _ in range(rng.randint(0, 3)):  # false positives
            lab = rng.randrange(3)
            l, w, h = sizes[lab]
            r, az = rng.uniform(3.0, 70.0), rng.uniform(-math.pi, math.pi)
            b_out.append([r * math.cos(az), r * math.sin(az), rng.uniform(-0.5, 0.5), l, w, h, rng.uniform(-math.pi, math.pi)])
            s_out.append(rng.random() * 0.6)
            l_out.append(lab)
        out.append({"sample_idx": i, "context_name": s["context_name"], "timestamp": s["timestamp"],
                    "pred_instances_3d": {"bboxes_3d": b_out, "scores_3d": s_out, "labels_3d": l_out}})
    return out


def check_d(cfg, val: Path, bin_path: str, work: Path, ds, raw, seed: int) -> Check:
    chk = Check("d (jittered predictions, ringaug eval against the devkit)")
    dump = jitter_dump(ds, raw, seed)
    path = work / "jitter.json"
    path.write_text(json.dumps(dump))
    out_json = work / "pred_jitter.json"
    try:
        ours = export_and_eval(bin_path, val, path, out_json, cfg.class_names)
    except RuntimeError as e:
        chk.fail(str(e))
        chk.summary = "export-preds / eval failed"
        return chk
    agree = compare_with_devkit(chk, "jitter", ours, val / "gt_nuscenes.json", out_json, val / "rig.json")
    n_pred = sum(len(d["pred_instances_3d"]["labels_3d"]) for d in dump)
    chk.summary = (f"{n_pred} predictions over {len(dump)} samples (seed {seed}): mAP {fmt(ours['map'])}, "
                   f"mATE {fmt(ours['mate'])}, mASE {fmt(ours['mase'])}, mAOE {fmt(ours['maoe'])}, "
                   f"NDS* {fmt(ours['nds_star'])}; {agree}")
    return chk


# ---------------------------------------------------------------------------------------------
# (e) the on-line transform (ringaug.mmdet3d) through configs/mmdet3d/petr_waymo_ringaug_online.py
# ---------------------------------------------------------------------------------------------


def import_ringaug_mmdet3d():
    """`ringaug` with this tree's Python files (ringaug/mmdet3d.py ...) over the installed native
    module, so the check tests the working tree even where the installed package is older."""
    import ringaug

    src = str(PY_SRC)
    if PY_SRC.is_dir() and src not in list(ringaug.__path__):
        ringaug.__path__.insert(0, src)
    import ringaug.mmdet3d as rm

    return ringaug, rm


def online_expected(s: dict, label_map: np.ndarray, pc_range) -> tuple[np.ndarray, np.ndarray]:
    """Augmenter boxes and labels after the class mapping, ObjectRangeFilter and ObjectNameFilter."""
    lab = label_map[np.asarray(s["gt_labels_3d"], dtype=np.int64)]
    b = np.asarray(s["gt_bboxes_3d"], dtype=np.float64).reshape(-1, 7)
    keep = lab >= 0
    b, lab = b[keep].astype(np.float32), lab[keep]
    r = np.asarray(pc_range, dtype=np.float32)
    keep = (b[:, 0] > r[0]) & (b[:, 1] > r[1]) & (b[:, 0] < r[3]) & (b[:, 1] < r[4])
    return b[keep], lab[keep]


def compare_online(chk: Check, where: str, out: dict, s: dict, label_map, pc_range, key) -> bool:
    """One packed sample against Augmenter.sample of its key; True when the images are equal."""
    import torch
    from mmdet3d.structures import LiDARInstance3DBoxes

    img = out["inputs"].get("img")
    want = s["img"]  # (5, H, W, 3) uint8, BGR
    n, h, w = want.shape[:3]
    if not isinstance(img, torch.Tensor) or tuple(img.shape) != (n, 3, h, w) or img.dtype != torch.uint8:
        chk.fail(f"{where}: inputs['img'] is {type(img).__name__} {getattr(img, 'shape', None)} "
                 f"{getattr(img, 'dtype', None)}, expected uint8 ({n}, 3, {h}, {w})")
        return False
    same_img = bool(np.array_equal(img.permute(0, 2, 3, 1).numpy(), want))
    meta = out["data_samples"].metainfo
    for k in ("img_shape", "ori_shape", "pad_shape"):
        if tuple(meta.get(k, ())) != (h, w):
            chk.fail(f"{where}: metainfo {k} {meta.get(k)} != ({h}, {w})")
    if meta.get("num_views") != 5 or meta.get("scale_factor") != 1.0:
        chk.fail(f"{where}: metainfo num_views {meta.get('num_views')}, scale_factor {meta.get('scale_factor')}")
    if (meta.get("context_name"), meta.get("timestamp")) != key:
        chk.fail(f"{where}: metainfo context_name/timestamp {meta.get('context_name')}, {meta.get('timestamp')}")
    mats = {}
    for k in ("cam2img", "lidar2cam", "lidar2img", "ori_cam2img"):
        m = meta.get(k)
        if not isinstance(m, list) or len(m) != 5:
            chk.fail(f"{where}: metainfo {k} is not a list of 5 ({type(m).__name__})")
            continue
        mats[k] = np.asarray(m, dtype=np.float64)
        ref = s["cam2img" if k == "ori_cam2img" else k]
        if mats[k].shape != (5, 4, 4) or not np.array_equal(mats[k], ref):
            chk.fail(f"{where}: metainfo {k} differs from Augmenter.sample's")
    if {"cam2img", "lidar2cam", "lidar2img"} <= set(mats):
        for v in range(5):
            d = rel_diff(mats["lidar2img"][v], mats["cam2img"][v] @ mats["lidar2cam"][v])
            if not d <= REL_TOL:
                chk.fail(f"{where}: view {v}: lidar2img != cam2img @ lidar2cam (rel. {d:.3g})")
    gt = out["data_samples"].gt_instances_3d
    boxes, labels = gt.get("bboxes_3d"), gt.get("labels_3d")
    want_b, want_l = online_expected(s, label_map, pc_range)
    if not isinstance(boxes, LiDARInstance3DBoxes) or tuple(boxes.tensor.shape) != (len(want_b), 7):
        chk.fail(f"{where}: gt_bboxes_3d {type(boxes).__name__} {tuple(getattr(getattr(boxes, 'tensor', None), 'shape', ()))}, "
                 f"expected LiDARInstance3DBoxes ({len(want_b)}, 7)")
    else:
        t = boxes.tensor.numpy()
        scale = np.maximum(1.0, np.abs(want_b[:, :6]))
        d_xyz = np.max(np.abs(t[:, :6] - want_b[:, :6]) / scale, initial=0.0)
        d_yaw = np.max(np.abs(wrap_angle(t[:, 6].astype(np.float64) - want_b[:, 6])), initial=0.0)
        if d_xyz > 1e-6 or d_yaw > 1e-5:
            chk.fail(f"{where}: gt_bboxes_3d differ from Augmenter.sample's (rel. {d_xyz:.3g}, yaw {d_yaw:.3g} rad)")
    if labels is None or not np.array_equal(labels.numpy(), want_l):
        chk.fail(f"{where}: gt_labels_3d {None if labels is None else labels.tolist()} != {want_l.tolist()}")
    return same_img


def check_e(cfg, train_db: Path, train_info: Path, max_samples: int | None, verbose: bool) -> Check:
    """The on-line config's train set, two epochs, workers 0 and 2 (persistent)."""
    from types import SimpleNamespace

    from mmdet3d.registry import DATASETS, HOOKS
    from mmdet3d.structures import LiDARInstance3DBoxes
    from mmdet3d.utils import register_all_modules
    from mmengine.runner import Runner

    chk = Check("e (on-line RingAugTransform through the on-line config)")
    register_all_modules()
    ringaug, rm = import_ringaug_mmdet3d()

    # The config: the transform in place of the loaders, the hook, the import, an epoch loop.
    ds_cfg = copy.deepcopy(cfg.train_dataloader.dataset)
    types = [t["type"] for t in ds_cfg.pipeline]
    if types[:1] != ["RingAugTransform"]:
        chk.fail(f"train pipeline starts with {types[:1]}, expected RingAugTransform")
    for bad in ("LoadMultiViewImageFromFiles", "LoadAnnotations3D", "ResizeCropFlipImage", "GlobalRotScaleTransImage"):
        if bad in types:
            chk.fail(f"train pipeline still has {bad}")
    if "ringaug.mmdet3d" not in cfg.get("custom_imports", {}).get("imports", []):
        chk.fail("custom_imports does not import ringaug.mmdet3d")
    hook_cfgs = [h for h in cfg.get("custom_hooks", []) if h.get("type") == "RingAugEpochHook"]
    if len(hook_cfgs) != 1:
        chk.fail(f"custom_hooks has {len(hook_cfgs)} RingAugEpochHook")
    if cfg.train_cfg.get("type") != "EpochBasedTrainLoop":
        chk.fail(f"train_cfg type {cfg.train_cfg.get('type')}, expected EpochBasedTrainLoop")
    if cfg.env_cfg.mp_cfg.mp_start_method != "fork":
        chk.fail(f"mp_start_method {cfg.env_cfg.mp_cfg.mp_start_method}, expected fork")
    if ds_cfg.get("filter_empty_gt", True):
        chk.fail("train dataset filter_empty_gt is not False")
    if not cfg.train_dataloader.get("persistent_workers"):
        chk.notes.append("the on-line config's train_dataloader is not persistent_workers=True")
    if chk.errors:
        chk.summary = "the on-line config is not as expected"
        return chk

    t_cfg = ds_cfg.pipeline[0]
    t_cfg.db = str(train_db)
    ds_cfg.data_root = str(train_info).rstrip("/") + "/"
    ann_file = ds_cfg.ann_file  # infos/train.json
    info = load_json(train_info / ann_file)
    raw = info["data_list"]
    if info["metainfo"].get("ringaug", {}).get("split") != "train":
        chk.notes.append(f"{ann_file}: metainfo ringaug.split is {info['metainfo'].get('ringaug', {}).get('split')!r}")
    n = min(len(raw), max_samples or len(raw))
    if n < len(raw):
        ds_cfg.indices = n
    ds = DATASETS.build(ds_cfg)
    if len(ds) != n:
        chk.fail(f"dataset has {len(ds)} samples, expected {n}")

    # The reference: Augmenter.sample of the same key, settings and epoch, in this process.
    transform = ds.pipeline.transforms[0]
    if not isinstance(transform, rm.RingAugTransform):
        chk.fail(f"the dataset's first transform is a {type(transform).__name__}")
        return chk
    aug = ringaug.Augmenter(str(train_db), config=transform.config, size=transform.size)
    index = {(c, int(ts)): i for i, (c, ts) in enumerate(aug.keys())}
    for s in raw[:n]:
        if (s["context_name"], s["timestamp"]) not in index:
            chk.fail(f"frame {s['context_name']} {s['timestamp']} of {ann_file} is not in {train_db}")
    if chk.errors:
        return chk
    classes = list(cfg.class_names)
    label_map = np.array([classes.index(c) if c in classes else -1 for c in rm.WAYMO_CLASSES], dtype=np.int64)
    seed = transform.seed
    refs: dict = {}

    def ref(epoch: int, i: int) -> dict:
        if (epoch, i) not in refs:
            refs[(epoch, i)] = aug.sample(i, epoch, seed, bgr=True)
        return refs[(epoch, i)]

    # A frame the database lacks: a KeyError naming it.
    try:
        transform(dict(context_name="segment-not-in-db", timestamp=123, box_type_3d=LiDARInstance3DBoxes))
        chk.fail("a frame missing from the database did not raise")
    except KeyError as e:
        if "segment-not-in-db" not in str(e) or "123" not in str(e):
            chk.fail(f"the KeyError for a missing frame does not name it: {e}")
    # The class mapping into another order (Cyclist not listed: dropped).
    other = rm.RingAugTransform(db=str(train_db), seed=seed, size=transform.size, config=transform.config,
                                classes=["Pedestrian", "Car"])
    r = other(copy.deepcopy(ds.get_data_info(0)))
    s0 = ref(rm.get_epoch(), index[(r["context_name"], r["timestamp"])])
    lab0 = np.asarray(s0["gt_labels_3d"])
    want_l = np.array([{0: 1, 1: 0}[x] for x in lab0 if x != 2], dtype=np.int64)
    if not np.array_equal(r["gt_labels_3d"], want_l) or len(r["gt_bboxes_3d"]) != len(want_l):
        chk.fail(f"classes=['Pedestrian', 'Car']: labels {r['gt_labels_3d'].tolist()} != {want_l.tolist()}")
    if not np.array_equal(r["ann_info"]["gt_labels_3d"], want_l) or len(r["instances"]) != len(lab0):
        chk.fail("ann_info / instances are not the sample's")

    hook = HOOKS.build(copy.deepcopy(hook_cfgs[0]))
    epochs = (0, 1)
    n_checked = n_boxes = 0
    seen_imgs: dict = {}  # (workers, epoch, index) -> image digest
    worker_pids: dict = {}
    t_loop = {}
    for workers in (0, 2):
        t0 = time.time()
        loader = Runner.build_dataloader(dict(
            dataset=ds, sampler=dict(type="DefaultSampler", shuffle=True), batch_size=1,
            num_workers=workers, persistent_workers=workers > 0), seed=1)
        try:
            for epoch in epochs:
                # What the runner does before each epoch: the hooks' before_train_epoch (ours and
                # DistSamplerSeedHook's sampler.set_epoch), then a new iterator over the loader.
                hook.before_train_epoch(SimpleNamespace(epoch=epoch))
                loader.sampler.set_epoch(epoch)
                got = set()
                for batch in loader:
                    for b in range(len(batch["data_samples"])):
                        out = {"inputs": {k: v[b] for k, v in batch["inputs"].items()},
                               "data_samples": batch["data_samples"][b]}
                        meta = out["data_samples"].metainfo
                        key = (meta.get("context_name"), meta.get("timestamp"))
                        where = f"workers {workers} epoch {epoch} {key[0]} {key[1]}"
                        if key not in index:
                            chk.fail(f"{where}: not a frame of the database")
                            continue
                        i = index[key]
                        got.add(i)
                        s = ref(epoch, i)
                        errors_before = len(chk.errors)
                        if not compare_online(chk, where, out, s, label_map, cfg.point_cloud_range, key):
                            stale = [e for e in range(max(epochs) + 1)
                                     if e != epoch and np.array_equal(out["inputs"]["img"].permute(0, 2, 3, 1).numpy(), ref(e, i)["img"])]
                            chk.fail(f"{where}: images differ from Augmenter.sample's"
                                     + (f"; they are epoch {stale[0]}'s: the epoch did not reach this process" if stale else ""))
                        seen_imgs[(workers, epoch, i)] = hashlib.sha256(out["inputs"]["img"].numpy().tobytes()).hexdigest()
                        n_checked += 1
                        n_boxes += len(out["data_samples"].gt_instances_3d.labels_3d)
                        if verbose:
                            print(f"  {where}: {'ok' if len(chk.errors) == errors_before else 'FAILED'}, "
                                  f"{len(out['data_samples'].gt_instances_3d.labels_3d)} boxes")
                if got != {index[(s['context_name'], s['timestamp'])] for s in raw[:n]}:
                    chk.fail(f"workers {workers} epoch {epoch}: saw database indices {sorted(got)}")
                it = getattr(loader, "_iterator", None)
                if workers:
                    worker_pids[(workers, epoch)] = [w.pid for w in getattr(it, "_workers", [])]
        finally:
            it = getattr(loader, "_iterator", None)
            if it is not None and hasattr(it, "_shutdown_workers"):
                it._shutdown_workers()
            del loader
        t_loop[workers] = time.time() - t0
    # Persistent: the same worker processes served both epochs, and the epoch changed what they made.
    pids = [worker_pids.get((2, e)) for e in epochs]
    if not pids[0] or pids[0] != pids[1] or len(pids[0]) != 2:
        chk.fail(f"workers 2: worker pids per epoch {pids}, expected the same two processes in both epochs")
    idx = sorted({i for (_, _, i) in seen_imgs})
    differ = sum(seen_imgs.get((0, 0, i)) != seen_imgs.get((0, 1, i)) for i in idx)
    if not differ:
        chk.fail("epoch 0 and epoch 1 gave the same images for every frame: the check cannot show the epoch arriving")
    chk.summary = (f"{n} frames x epochs {list(epochs)} x workers 0 and 2 (persistent, pids {pids[0]} in both "
                   f"epochs) = {n_checked} samples against Augmenter.sample (images BGR, matrices, {n_boxes} boxes); "
                   f"{differ} of {len(idx)} frames differ between the epochs; "
                   f"{t_loop.get(0, 0):.1f} s with 0 workers, {t_loop.get(2, 0):.1f} s with 2")
    return chk


# ---------------------------------------------------------------------------------------------
# A hand-made export (--make-fixture), independent of ringaug and of mmdet3d's box code
# ---------------------------------------------------------------------------------------------

FIX_H, FIX_W = 352, 800
# name, yaw (deg), position (m), pitch (deg, positive = down)
FIX_RIG = [("CAM_FRONT", 0.0, (1.5, 0.0, 2.1), 1.0), ("CAM_FRONT_LEFT", 45.0, (1.4, 0.1, 2.1), 0.5),
           ("CAM_FRONT_RIGHT", -45.0, (1.4, -0.1, 2.1), 0.5), ("CAM_SIDE_LEFT", 90.0, (1.2, 0.2, 2.1), 0.0),
           ("CAM_SIDE_RIGHT", -90.0, (1.2, -0.2, 2.1), 0.0)]
FIX_F = 560.0
FIX_SIZES = {0: (4.6, 2.0, 1.7), 1: (0.8, 0.7, 1.8), 2: (1.8, 0.7, 1.7)}


def fixture_camera(k: int) -> tuple[np.ndarray, np.ndarray]:
    _, yaw, pos, pitch = FIX_RIG[k]
    cy, sy = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    cp, sp = math.cos(math.radians(pitch)), math.sin(math.radians(pitch))
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])  # positive pitch looks down
    r_vc = rz @ ry  # vehicle from camera body (x forward, y left, z up)
    opencv_from_body = np.array([[0, -1, 0], [0, 0, -1], [1, 0, 0]], dtype=np.float64)
    rot = opencv_from_body @ r_vc.T
    lidar2cam = np.eye(4)
    lidar2cam[:3, :3] = rot
    lidar2cam[:3, 3] = -rot @ np.asarray(pos)
    cam2img = np.array([[FIX_F, 0, FIX_W / 2 + 3.25 * k, 0], [0, FIX_F, FIX_H / 2 - 20 + 2.5 * k, 0],
                        [0, 0, 1, 0], [0, 0, 0, 1]], dtype=np.float64)
    return cam2img, lidar2cam


def fixture_corners(b) -> np.ndarray:
    """Own corner code (not mmdet3d's): bottom-centre box, l along the heading, yaw CCW from +x."""
    x, y, z, l, w, h, yaw = b
    c, s = math.cos(yaw), math.sin(yaw)
    out = []
    for dx in (-l / 2, l / 2):
        for dy in (-w / 2, w / 2):
            for dz in (0.0, h):
                out.append([x + c * dx - s * dy, y + s * dx + c * dy, z + dz])
    return np.asarray(out)


def fixture_boxes(rng: random.Random, n: int, near_box: bool) -> list:
    boxes = []
    while len(boxes) < n:
        lab = rng.choice([0, 0, 1, 2])
        l, w, h = (v * rng.uniform(0.9, 1.1) for v in FIX_SIZES[lab])
        r, az = rng.uniform(6.0, 45.0), math.radians(rng.uniform(-120.0, 120.0))
        x, y = r * math.cos(az), r * math.sin(az)
        if any(math.hypot(x - b[0][0], y - b[0][1]) < 3.0 for b in boxes):
            continue
        boxes.append(([x, y, -0.1 + rng.uniform(-0.2, 0.2), l, w, h, rng.uniform(-math.pi, math.pi)], lab))
    if near_box:
        # Beside the ego, partly behind the FRONT camera: clipped at the near plane there.
        boxes.append(([1.0, 3.2, 0.0, 4.6, 2.0, 1.6, 0.05], 0))
    return boxes


def fixture_sample(out: Path, stem: str, idx: int, rng: random.Random, context: str, ts: int, ids: bool,
                   epoch: int | None) -> dict:
    import cv2

    boxes = fixture_boxes(rng, rng.randint(4, 9), near_box=ids)
    images = {}
    for k, (cam, *_rest) in enumerate(FIX_RIG):
        cam2img, lidar2cam = fixture_camera(k)
        lidar2img = cam2img @ lidar2cam
        yy, xx = np.mgrid[0:FIX_H, 0:FIX_W]
        img = np.stack([(xx * 255 // FIX_W), (yy * 255 // FIX_H), np.full_like(xx, 40 * k)], axis=-1).astype(np.uint8)
        id_img = np.zeros((FIX_H, FIX_W), dtype=np.uint16)
        depth = [float(np.linalg.norm(b[:2])) for b, _ in boxes]
        centres = np.c_[xx.ravel() + 0.5, yy.ravel() + 0.5]
        for j in sorted(range(len(boxes)), key=lambda j: -depth[j]):  # far to near
            hull, _ = projected_hull(fixture_corners(boxes[j][0]), lidar2img)
            if len(hull) < 3:
                continue
            lo = np.floor(hull.min(0)).astype(int)
            hi = np.ceil(hull.max(0)).astype(int)
            if hi[0] < 0 or hi[1] < 0 or lo[0] >= FIX_W or lo[1] >= FIX_H:
                continue
            m = inside_hull(centres, hull).reshape(FIX_H, FIX_W)
            id_img[m] = j + 1
            img[m] = (60 + 40 * boxes[j][1], 200 - 13 * j % 150, 90 + 17 * j % 160)
        rel = f"{stem}_{cam[4:]}.jpg"
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(out / rel), img, [cv2.IMWRITE_JPEG_QUALITY, 90])
        v = {"img_path": rel, "height": FIX_H, "width": FIX_W, "cam2img": cam2img.tolist(),
             "lidar2cam": lidar2cam.tolist(), "lidar2img": lidar2img.tolist()}
        if ids:
            v["ids_path"] = f"{stem}_{cam[4:]}_ids.png"
            cv2.imwrite(str(out / v["ids_path"]), id_img)
        images[cam] = v
    meta = {"index": idx, "frame": idx, "empty": False, "rig": [0.0] * 6}
    if epoch is not None:
        meta = {"epoch": epoch, **meta}
    return {"sample_idx": idx, "context_name": context, "timestamp": ts, "images": images,
            "instances": [{"bbox_3d": b, "bbox_label_3d": lab, "inserted": True} for b, lab in boxes],
            "ringaug": meta}


def make_fixture(root: Path, seed: int = 7) -> None:
    rng = random.Random(seed)
    metainfo = {"dataset": "waymo", "version": "ringaug-1", "info_version": "mmdet3d_v1.4",
                "classes": ["Car", "Pedestrian", "Cyclist"], "ringaug": {"fixture": "tools/mmdet3d_check.py"}}
    ep = root / "epochs"
    (ep / "infos").mkdir(parents=True, exist_ok=True)
    everything = []
    for e in range(2):
        data = [fixture_sample(ep, f"images/epoch_{e:03d}/{i:06d}", e * 2 + i, rng, f"segment-fixture-{i}",
                               1_500_000_000_000_000 + 100_000 * i, True, e) for i in range(2)]
        (ep / "infos" / f"epoch_{e:03d}.json").write_text(json.dumps({"metainfo": metainfo, "data_list": data}))
        everything += data
    (ep / "infos" / "all_epochs.json").write_text(json.dumps({"metainfo": metainfo, "data_list": everything}))
    val = root / "val"
    (val / "infos").mkdir(parents=True, exist_ok=True)
    data = [fixture_sample(val, f"images/val/{i:06d}", i, rng, f"segment-val-{i // 2}",
                           1_600_000_000_000_000 + 100_000 * i, False, None) for i in range(3)]
    (val / "infos" / "val.json").write_text(json.dumps({"metainfo": metainfo, "data_list": data}))
    names = {0: "vehicle", 1: "pedestrian", 2: "cyclist"}
    results = {}
    for s in data:
        tok = f"{s['context_name']}_{s['timestamp']}"
        res = []
        for inst in s["instances"]:
            x, y, z, l, w, h, yaw = inst["bbox_3d"]
            res.append({"sample_token": tok, "translation": [x, y, z + h / 2], "size": [w, l, h],
                        "rotation": [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)], "velocity": [0.0, 0.0],
                        "detection_name": names[inst["bbox_label_3d"]], "detection_score": -1.0,
                        "attribute_name": "", "num_pts": 10})
        results[tok] = res
    meta = {"use_camera": True, "use_lidar": False, "use_radar": False, "use_map": False, "use_external": False}
    (val / "gt_nuscenes.json").write_text(json.dumps({"meta": meta, "results": results}))
    hfov = math.degrees(2 * math.atan(FIX_W / 2 / FIX_F))
    (val / "rig.json").write_text(json.dumps({"cameras": [
        {"name": n[4:], "yaw_deg": yaw, "hfov_deg": hfov} for n, yaw, _, _ in FIX_RIG]}))
    print(f"fixture: {ep} (2 epochs x 2 samples, with ids) and {val} (3 samples)")


# ---------------------------------------------------------------------------------------------


# ---------------------------------------------------------------------------------------------
# (m): the paper's Waymo-Mono setting, through mmdet3d's monocular loading
# ---------------------------------------------------------------------------------------------

MONO_TOL = 1e-4  # m / rad: mmdet3d's float32 camera boxes converted back, against the float64 infos
MONO_PIPELINE = [
    dict(type="LoadImageFromFileMono3D", backend_args=None),
    dict(type="LoadAnnotations3D", with_bbox=True, with_label=True, with_attr_label=False, with_bbox_3d=True,
         with_label_3d=True, with_bbox_depth=True),
    dict(type="Pack3DDetInputs",
         keys=["img", "gt_bboxes", "gt_bboxes_labels", "gt_bboxes_3d", "gt_labels_3d", "centers_2d", "depths"]),
]


MONO_TEST_PIPELINE = [
    dict(type="LoadImageFromFileMono3D", backend_args=None),
    dict(type="Pack3DDetInputs", keys=["img"]),
]


def mono_dataset(root: Path, ann_file: str, test_mode: bool):
    """mmdet3d's WaymoDataset as its monocular configs build it (FCOS3D / PGD on Waymo:
    `load_type='fov_image_based'`, camera boxes), over one view: CAM_FRONT."""
    from mmdet3d.registry import DATASETS
    from mmdet3d.utils import register_all_modules

    register_all_modules()
    return DATASETS.build(dict(
        type="WaymoDataset", data_root=str(root).rstrip("/") + "/", ann_file=ann_file,
        data_prefix=dict(pts="", CAM_FRONT=""), pipeline=MONO_TEST_PIPELINE if test_mode else MONO_PIPELINE, modality=dict(use_lidar=False, use_camera=True),
        load_type="fov_image_based", default_cam_key="CAM_FRONT", box_type_3d="Camera", test_mode=test_mode,
        filter_empty_gt=False, metainfo=dict(classes=("Car", "Pedestrian", "Cyclist"))))


def check_m(epochs: Path, val: Path, max_samples: int | None) -> Check:
    """FRONT-only epochs (with --ids) and a FRONT-only validation export through mmdet3d's monocular
    loading: every frame one CAM_FRONT sample, its image the JPEG, its camera boxes (mmdet3d's
    CameraInstance3DBoxes, converted back by mmdet3d's Box3DMode with correct_yaw) the frame's
    LiDAR-frame instances, centers_2d and depths the gravity centres projected by cam2img, every
    2D box enclosing the ids pixels of its object, every object with pixels in the view present."""
    import cv2
    import torch
    from mmdet3d.structures import Box3DMode, CameraInstance3DBoxes, points_cam2img

    chk = Check("m (Waymo-Mono: one view through mmdet3d's monocular loading)")
    raw = load_json(epochs / "infos" / "all_epochs.json")["data_list"]
    ds = mono_dataset(epochs, "infos/all_epochs.json", test_mode=False)
    if len(ds) != len(raw):
        chk.fail(f"dataset has {len(ds)} samples, the infos {len(raw)} frames")
        return chk
    n = min(len(raw), max_samples or len(raw))
    boxes = px_total = px_in = 0
    worst_box = worst_centre = 0.0
    for i in range(n):
        s, out = raw[i], ds[i]
        where = f"sample {i}"
        if list(s["images"]) != ["CAM_FRONT"]:
            chk.fail(f"{where}: images {list(s['images'])}, expected CAM_FRONT alone")
            continue
        v = s["images"]["CAM_FRONT"]
        img = out["inputs"]["img"]
        ref = cv2.imread(str(epochs / v["img_path"]), cv2.IMREAD_UNCHANGED)
        if tuple(img.shape) != (3, v["height"], v["width"]) or not np.array_equal(img.permute(1, 2, 0).numpy(), ref):
            chk.fail(f"{where}: img {tuple(img.shape)} is not the pixels of {v['img_path']}")
        d = out["data_samples"]
        gt3d = d.gt_instances_3d.bboxes_3d
        if not isinstance(gt3d, CameraInstance3DBoxes):
            chk.fail(f"{where}: gt_bboxes_3d is {type(gt3d).__name__}, expected CameraInstance3DBoxes")
            continue
        cam = s["cam_instances"]["CAM_FRONT"]
        if len(gt3d) != len(cam):
            chk.fail(f"{where}: {len(gt3d)} camera boxes for {len(cam)} cam_instances")
            continue
        lidar2cam = np.asarray(v["lidar2cam"], dtype=np.float64)
        cam2img = np.asarray(v["cam2img"], dtype=np.float64)
        frame_boxes = np.asarray([x["bbox_3d"] for x in s["instances"]], dtype=np.float64).reshape(-1, 7)
        cam_t = CameraInstance3DBoxes(torch.tensor([c["bbox_3d"] for c in cam], dtype=torch.float64).reshape(-1, 7))
        # (mmdet3d holds boxes in float32.)
        rt = torch.tensor(np.linalg.inv(lidar2cam), dtype=cam_t.tensor.dtype)
        back = cam_t.convert_to(Box3DMode.LIDAR, rt_mat=rt, correct_yaw=True)
        back = back.tensor.numpy()
        match = []
        for k, b in enumerate(back):
            dist = np.abs(frame_boxes[:, :6] - b[:6]).max(axis=1) if len(frame_boxes) else np.zeros(0)
            yaw = np.abs(wrap_angle(frame_boxes[:, 6] - b[6])) if len(frame_boxes) else np.zeros(0)
            j = int(np.argmin(dist + yaw)) if len(dist) else -1
            err = float(dist[j] + yaw[j]) if j >= 0 else float("inf")
            worst_box = max(worst_box, err)
            if err > MONO_TOL:
                chk.fail(f"{where} cam_instance {k}: mmdet3d's conversion back is {b.tolist()}, no instance within {MONO_TOL} (nearest {err:.3g})")
            match.append(j)
        # Centres and depths: the gravity centres projected by mmdet3d's points_cam2img.
        if len(cam):
            proj = points_cam2img(cam_t.gravity_center, torch.tensor(cam2img[:3, :3], dtype=cam_t.tensor.dtype),
                                  with_depth=True).numpy()
            c2d = d.gt_instances_3d.centers_2d.numpy() if hasattr(d.gt_instances_3d, "centers_2d") else None
            dep = d.gt_instances_3d.depths.numpy() if hasattr(d.gt_instances_3d, "depths") else None
            if c2d is None or dep is None:
                chk.fail(f"{where}: packed sample lacks centers_2d / depths")
            else:
                e = max(float(np.abs(c2d - proj[:, :2]).max()), float(np.abs(dep - proj[:, 2]).max()))
                worst_centre = max(worst_centre, e)
                if e > 1e-2:
                    chk.fail(f"{where}: centers_2d / depths off the projected gravity centres by {e:.3g}")
        # The ids layer: every object shown is a cam_instance, and its 2D box encloses its pixels.
        if v.get("ids_path"):
            ids = cv2.imread(str(epochs / v["ids_path"]), cv2.IMREAD_UNCHANGED)
            shown = sorted(set(int(x) - 1 for x in np.unique(ids) if x > 0))
            if shown != sorted(match):
                chk.fail(f"{where}: objects with pixels {shown}, cam_instances of {sorted(match)}")
            b2d = d.gt_instances_3d.bboxes.numpy() if hasattr(d.gt_instances_3d, "bboxes") else d.gt_instances.bboxes.numpy()
            for k, j in enumerate(match):
                ys, xs = np.nonzero(ids == j + 1)
                x0, y0, x1, y1 = b2d[k]
                inside = (xs + 0.5 >= x0 - 1e-3) & (xs + 0.5 <= x1 + 1e-3) & (ys + 0.5 >= y0 - 1e-3) & (ys + 0.5 <= y1 + 1e-3)
                px_total += len(xs)
                px_in += int(inside.sum())
        boxes += len(cam)
    share = px_in / max(px_total, 1)
    if px_total == 0:
        chk.fail("no ids pixels were checked (write the epochs with --ids)")
    elif share < MIN_SHARE:
        chk.fail(f"2D boxes enclose {share:.4f} of their objects' pixels (< {MIN_SHARE})")
    # The FRONT-only validation export loads in test mode with its camera annotations.
    vds = mono_dataset(val, "infos/val.json", test_mode=True)
    vraw = load_json(val / "infos" / "val.json")["data_list"]
    if len(vds) != len(vraw) or any(list(f["images"]) != ["CAM_FRONT"] for f in vraw):
        chk.fail(f"val: {len(vds)} samples for {len(vraw)} frames, or a frame with more than CAM_FRONT")
    for i in range(min(len(vds), len(vraw))):
        ev = vds[i]["data_samples"].eval_ann_info
        want = len(vraw[i]["cam_instances"]["CAM_FRONT"])
        if ev is None or len(ev["gt_bboxes_3d"]) != want:
            chk.fail(f"val sample {i}: eval annotations {None if ev is None else len(ev['gt_bboxes_3d'])}, "
                     f"cam_instances {want}")
    chk.summary = (f"{n} samples, {boxes} camera boxes back to the frame's boxes within {worst_box:.2g}, "
                   f"centres within {worst_centre:.2g} px/m, 2D boxes enclose {100 * share:.2f}% of "
                   f"{px_total} pixels; val {len(vds)} samples")
    return chk

def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__.split("\n\n", 1)[1])
    ap.add_argument("--epochs", type=Path, help="ringaug epochs output (infos/all_epochs.json, images, ids)")
    ap.add_argument("--val", type=Path, help="ringaug export --split val output")
    ap.add_argument("--bin", help="the ringaug binary (export-preds, eval)")
    ap.add_argument("--train-db", type=Path, help="the database the train export was made from (e)")
    ap.add_argument("--train-info", type=Path, help="ringaug export --split train --db TRAIN_DB output (e)")
    ap.add_argument("--checks", default="a,b,c,d", help="which checks to run (default: a,b,c,d; e and m on request)")
    ap.add_argument("--mono-epochs", type=Path, help="ringaug epochs --cameras FRONT --ids output (m)")
    ap.add_argument("--mono-val", type=Path, help="ringaug export --cameras FRONT output (m)")
    ap.add_argument("--max-samples", type=int, help="at most this many samples per set in a, b, c")
    ap.add_argument("--work", type=Path, help="folder for the prediction files (default: a temporary one)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the jitter (d)")
    ap.add_argument("--verbose", action="store_true", help="a line per sample in a")
    ap.add_argument("--cfg-options", nargs="+", default=[], metavar="KEY=VALUE",
                    help="override config keys as tools/train.py does (e.g. img_h=480 img_w=960)")
    ap.add_argument("--make-fixture", type=Path, metavar="DIR",
                    help="write a hand-made DIR/epochs and DIR/val in ringaug's formats and exit")
    args = ap.parse_args()

    if args.make_fixture:
        make_fixture(args.make_fixture)
        return 0
    checks = set(args.checks.replace(" ", "").split(","))
    if not checks <= set("abcdem"):
        ap.error(f"--checks: unknown {sorted(checks - set('abcdem'))}")
    if "m" in checks and not (args.mono_epochs and args.mono_val):
        ap.error("check m needs --mono-epochs and --mono-val")
    if "e" in checks and not (args.train_db and args.train_info):
        ap.error("check e needs --train-db and --train-info")
    if checks & {"a", "b"} and not args.epochs:
        ap.error("checks a and b need --epochs")
    if checks & {"c", "d"} and not args.val:
        ap.error("checks c and d need --val")
    if "d" in checks and not args.bin:
        ap.error("check d needs --bin")
    bin_path = str(Path(args.bin).resolve()) if args.bin else None

    t0 = time.time()
    quiet_mmengine()
    from mmengine.config import DictAction

    options: dict = {}
    if args.cfg_options:
        ns = argparse.Namespace()
        DictAction(option_strings=["--cfg-options"], dest="o")(None, ns, args.cfg_options)
        options = ns.o
    cfg = load_config(options)
    import mmdet3d
    import mmengine
    import torch

    print(f"config {CONFIG.relative_to(REPO)}; python {sys.executable}; torch {torch.__version__}, "
          f"mmengine {mmengine.__version__}, mmdet3d {mmdet3d.__version__}")
    done: list[Check] = []
    if "a" in checks:
        print(f"[a] train set {args.epochs}")
        done.append(check_a(cfg, args.epochs, args.max_samples, args.verbose))
    if "b" in checks:
        print(f"[b] ids of {args.epochs}")
        done.append(check_b(args.epochs, args.max_samples))
    if checks & {"c", "d"}:
        tmp = None
        if args.work:
            work = args.work
            work.mkdir(parents=True, exist_ok=True)
        else:
            tmp = tempfile.mkdtemp(prefix="mmdet3d_check_")
            work = Path(tmp)
        try:
            print(f"[c] val set {args.val}; prediction files in {work}")
            chk_c, ds, raw = check_c(cfg, args.val, bin_path if "c" in checks else None, work,
                                     args.max_samples)
            if "c" in checks:
                done.append(chk_c)
            elif not chk_c.ok:
                done.append(chk_c)  # the val set did not even load as it should
            if "d" in checks:
                print("[d] jittered predictions")
                done.append(check_d(cfg, args.val, bin_path, work, ds, raw, args.seed))
        finally:
            if tmp:
                shutil.rmtree(tmp, ignore_errors=True)
    if "e" in checks:
        cfg_online = load_config(options, ONLINE_CONFIG)
        print(f"[e] on-line transform: {ONLINE_CONFIG.relative_to(REPO)}, database {args.train_db}, "
              f"train export {args.train_info}")
        done.append(check_e(cfg_online, args.train_db, args.train_info, args.max_samples, args.verbose))
    if "m" in checks:
        print(f"[m] Waymo-Mono: {args.mono_epochs}, {args.mono_val}")
        done.append(check_m(args.mono_epochs, args.mono_val, args.max_samples))
    print()
    for chk in done:
        for note in chk.notes:
            print(f"note [{chk.name}]: {note}")
    for chk in done:
        print(chk.line())
    failed = [c for c in done if not c.ok]
    print(f"{len(done) - len(failed)} passed, {len(failed)} failed ({time.time() - t0:.1f} s)")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
