"""Training and evaluation data: ringaug's info files (an `ringaug export` or `ringaug epochs`
folder) read as PETR reads them, PETR's default image augmentations for the baseline, and the
on-line path through `ringaug.torch.RingDataset`."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Iterator

import numpy as np
from PIL import Image

VIEWS = ("CAM_FRONT", "CAM_FRONT_LEFT", "CAM_FRONT_RIGHT", "CAM_SIDE_LEFT", "CAM_SIDE_RIGHT")


class InfoSet:
    """The samples of one info file, with the folder its image paths are relative to."""

    def __init__(self, root: Path, info: Path, filter_empty_gt: bool = False) -> None:
        self.root = root
        with open(info) as f:
            self.data = json.load(f)["data_list"]
        if filter_empty_gt:
            # mmdet3d's training default (Det3DDataset filter_empty_gt=True): a frame without a
            # label is not a training sample (`ringaug epochs` leaves such samples out too).
            self.data = [d for d in self.data if d.get("instances")]
        if not self.data:
            raise SystemExit(f"downstream: {info} holds no sample")

    def __len__(self) -> int:
        return len(self.data)

    def load(self, i: int) -> dict[str, Any]:
        """Sample i: img (5, H, W, 3) uint8 RGB, cam2img / lidar2cam (5, 4, 4), boxes (N, 7),
        labels (N,), and its frame key."""
        d = self.data[i]
        imgs, k, e = [], [], []
        for v in VIEWS:
            view = d["images"][v]
            with Image.open(self.root / view["img_path"]) as im:
                imgs.append(np.asarray(im.convert("RGB")))
            k.append(np.asarray(view["cam2img"], np.float64))
            e.append(np.asarray(view["lidar2cam"], np.float64))
        inst = d.get("instances", [])
        boxes = np.asarray([x["bbox_3d"] for x in inst], np.float64).reshape(-1, 7)
        labels = np.asarray([x["bbox_label_3d"] for x in inst], np.int64)
        inserted = np.asarray([bool(x.get("inserted", False)) for x in inst], bool)
        return {"img": np.stack(imgs), "cam2img": np.stack(k), "lidar2cam": np.stack(e), "boxes": boxes,
                "labels": labels, "inserted": inserted, "context_name": d["context_name"],
                "timestamp": d["timestamp"]}


class Stream:
    """The order a run consumes samples in: epoch after epoch of a list of info sets (an
    `ringaug epochs` folder: its epochs in order, each in its own drawn order; an export: one set,
    reshuffled each pass from (seed, pass))."""

    def __init__(self, sets: list[InfoSet], seed: int, reshuffle: bool) -> None:
        self.sets, self.seed, self.reshuffle = sets, seed, reshuffle

    def __iter__(self) -> Iterator[tuple[InfoSet, int]]:
        p = 0
        while True:
            s = self.sets[p % len(self.sets)]
            order = np.arange(len(s))
            if self.reshuffle:
                order = np.random.default_rng([self.seed, p]).permutation(len(s))
            for i in order:
                yield s, int(i)
            p += 1


def epochs_sets(folder: Path) -> list[InfoSet]:
    infos = sorted((folder / "infos").glob("epoch_*.json"))
    if not infos:
        raise SystemExit(f"downstream: {folder} has no infos/epoch_*.json (not a finished `ringaug epochs` folder)")
    return [InfoSet(folder, p) for p in infos]


def export_set(folder: Path, split: str, filter_empty_gt: bool = False) -> InfoSet:
    return InfoSet(folder, folder / "infos" / f"{split}.json", filter_empty_gt)


# ---------------------------------------------------------------------------------------------
# The baseline's augmentations: PETR's ResizeCropFlipImage (without flip) and
# GlobalRotScaleTransImage, with their default ranges for a 1/2-resolution input.


def scale_crop(img: np.ndarray, new_wh: tuple[int, int], crop_xy: tuple[int, int],
               out_hw: tuple[int, int]) -> np.ndarray:
    """Resize one view to new_wh and keep the out_hw window at crop_xy (black where it runs past
    the resized image). The callers move the intrinsics."""
    (nw, nh), (x0, y0), (oh, ow) = new_wh, crop_xy, out_hw
    im = np.asarray(Image.fromarray(img).resize((nw, nh), Image.BILINEAR))
    out = np.zeros((oh, ow, 3), np.uint8)
    crop = im[y0:y0 + oh, x0:x0 + ow]
    out[: crop.shape[0], : crop.shape[1]] = crop
    return out


def resize_crop(img: np.ndarray, k: np.ndarray, ratio: float, out_hw: tuple[int, int],
                rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Scale one view by `ratio`, then crop (or pad at the right/bottom) to out_hw at a random
    horizontal and vertical offset; the intrinsics follow."""
    h, w = img.shape[:2]
    oh, ow = out_hw
    nh, nw = max(1, round(h * ratio)), max(1, round(w * ratio))
    x0 = int(rng.integers(0, nw - ow + 1)) if nw > ow else 0
    y0 = int(rng.integers(0, nh - oh + 1)) if nh > oh else 0
    out = scale_crop(img, (nw, nh), (x0, y0), out_hw)
    k2 = k.copy()
    k2[0, 0] *= nw / w
    k2[0, 2] = k[0, 2] * nw / w - x0
    k2[1, 1] *= nh / h
    k2[1, 2] = k[1, 2] * nh / h - y0
    return out, k2


def global_rot_scale(s: dict[str, Any], rot: float, scale: float) -> None:
    """Rotate the world about the vehicle z axis and scale it: boxes move, the cameras' extrinsics
    take the inverse, so the images stay right (GlobalRotScaleTransImage)."""
    c, sn = math.cos(rot), math.sin(rot)
    t = np.eye(4)
    t[:3, :3] = scale * np.array([[c, -sn, 0], [sn, c, 0], [0, 0, 1]])
    b = s["boxes"].copy()
    if len(b):
        xyz = b[:, :3] @ t[:3, :3].T
        b[:, :3] = xyz
        b[:, 3:6] *= scale
        b[:, 6] = b[:, 6] + rot
    s["boxes"] = b
    s["lidar2cam"] = np.stack([e @ np.linalg.inv(t) for e in s["lidar2cam"]])


def petr_augment(s: dict[str, Any], rng: np.random.Generator, ratio_range: tuple[float, float],
                 rot_range: float, scale_range: tuple[float, float]) -> dict[str, Any]:
    oh, ow = s["img"].shape[1:3]
    imgs, ks = [], []
    ratio = float(rng.uniform(*ratio_range))  # one scale for the ring, as PETR draws it
    for img, k in zip(s["img"], s["cam2img"]):
        im, k2 = resize_crop(img, k, ratio, (oh, ow), rng)
        imgs.append(im)
        ks.append(k2)
    s = dict(s, img=np.stack(imgs), cam2img=np.stack(ks))
    global_rot_scale(s, float(rng.uniform(-rot_range, rot_range)), float(rng.uniform(*scale_range)))
    return s


def fit_view(img: np.ndarray, k: np.ndarray, out_hw: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Any view to the model's input size the way `ringaug export` lays views out: scaled alike
    in both axes to the width, then rows around the principal point kept (or black rows added at
    the bottom)."""
    h, w = img.shape[:2]
    oh, ow = out_hw
    if (h, w) == (oh, ow):
        return img, k
    sc = ow / w
    nh = max(1, round(h * sc))
    y0 = min(max(0, round(sc * k[1, 2] - oh / 2)), max(0, nh - oh))
    out = scale_crop(img, (ow, nh), (0, y0), out_hw)
    k2 = k.copy()
    k2[0, 0] *= sc
    k2[0, 2] *= sc
    k2[1, 1] *= sc
    k2[1, 2] = k[1, 2] * sc - y0
    return out, k2
