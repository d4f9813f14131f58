"""ringaug inside mmdetection3d 1.x: on-line recomposition in PETR's train pipeline.

Importing this module imports mmdet3d (and so torch) and registers two things in mmdet3d's
registries (`import ringaug` alone imports neither):

- `RingAugTransform` (TRANSFORMS): takes the place of `LoadMultiViewImageFromFiles`,
  `LoadAnnotations3D`, `ResizeCropFlipImage` and `GlobalRotScaleTransImage` in PETR's train
  pipeline (docs/mmdet3d.md#online-transform). Each frame of the info file is recomposed anew
  every epoch: the result is `Augmenter.sample(index, epoch, seed)` of the frame's database index,
  the sample `ringaug epochs` would write for that key (before JPEG encoding).
- `RingAugEpochHook` (HOOKS): hands the runner's epoch to every transform, also inside
  persistent DataLoader workers (below).

A config uses them with (configs/mmdet3d/petr_waymo_ringaug_online.py does this):

    custom_imports = dict(imports=['projects.PETR.petr', 'ringaug.mmdet3d'])
    custom_hooks = [dict(type='RingAugEpochHook')]
    train_pipeline = [
        dict(type='RingAugTransform', db='db/train', seed=0, classes=class_names),
        dict(type='ObjectRangeFilter', point_cloud_range=point_cloud_range),
        dict(type='ObjectNameFilter', classes=class_names),
        dict(type='Pack3DDetInputs', keys=['img', 'gt_bboxes_3d', 'gt_labels_3d'], ...),
    ]

with the train set's `ann_file` = the info file `ringaug export --split train --db DB` writes for
the same database (its frames carry `context_name` and `timestamp`), `filter_empty_gt=False` and
an epoch-based train loop.

**How a frame finds its sample.** The transform keys on the info's (`context_name`,
`timestamp`), looked up in `Augmenter.keys()`, never on `sample_idx` (the dataset position, which
changes under ConcatDataset or a refetch; docs/mmdet3d.md#online-transform). A frame the database
lacks raises a KeyError naming it.

**How the epoch reaches the workers** (docs/mmdet3d.md#online-transform, the shared-memory
route). mmengine calls `set_epoch` only on the sampler, and persistent workers
(`persistent_workers=True`, PETR's setting) are forked once, so no attribute set on the dataset or
the transforms in the main process after that fork ever reaches them. Instead, importing this
module allocates one 64-bit integer in shared memory (`multiprocessing.Value`); `custom_imports`
imports it in the main process when the config is read, before the runner builds the DataLoader,
so every worker forked later maps the same memory.
`RingAugEpochHook.before_train_epoch` writes `runner.epoch` there (in the main process, before
the epoch's iterator is created, so before any index of the epoch is sent to a worker), and the
transform reads it for every sample. Without the hook (a dataset used outside a Runner) the epoch
is 0, or what `set_epoch` last wrote. This needs the `fork` start method (mmdet3d's default,
`env_cfg.mp_cfg.mp_start_method='fork'`): a spawned (or forkserver) worker imports this module
afresh and gets memory of its own, which nobody writes; the transform then raises instead of silently training
epoch 0 forever, and the hook refuses a non-fork start method before training starts.

**Results** (docs/mmdet3d.md#online-transform): `img` a list of five H×W×3 uint8 views (BGR by
default, mmcv's order, as cv2 decodes the pre-cached JPEGs), `img_shape` = `ori_shape` =
`pad_shape` = (H, W), `cam2img` / `lidar2cam` / `lidar2img` (= cam2img · lidar2cam) /
`ori_cam2img` lists of five 4×4 float64, `gt_bboxes_3d` a `LiDARInstance3DBoxes` (N, 7, bottom
centre, in the moved rig's vehicle frame) and `gt_labels_3d` int64 in the order of `classes`
(ringaug's 0 Car, 1 Pedestrian, 2 Cyclist mapped by name; a class `classes` does not list is
dropped), `num_views` = 5, `num_ref_frames` = 0, `scale_factor` = 1.0 and `img_norm_cfg` (as
LoadMultiViewImageFromFiles sets them), `context_name`, `timestamp`, `sample_idx` and the
dataset's other keys kept.

**Annotations.** The info file's `instances` are the raw frame's labels, not the sample's. So
LoadAnnotations3D does not belong before this transform, and nothing it would have read is left
stale: `ann_info` is replaced by the sample's (what WaymoDataset.parse_ann_info would give for
it: `gt_bboxes_3d`, `gt_labels_3d`, empty `gt_bboxes`, `gt_bboxes_labels`, `centers_2d`,
`depths`), as are `instances` (the sample's objects, ringaug's labels) and `eval_ann_info` when
present; keys LoadAnnotations3D writes that a camera-only Waymo info cannot fill (`gt_bboxes`,
`gt_bboxes_labels`, `centers_2d`, `depths`) are reset to those empty arrays when present and
`attr_labels` is removed, so a LoadAnnotations3D left before it changes nothing. The per-camera
`images[CAM]` matrices and sizes become the sample's; their `img_path` (and the top-level
`img_path`) still name the frame's un-augmented exported views, which nothing reads. Set
`filter_empty_gt=False`: the dataset's own empty-GT test reads the raw frame's labels, not the
sample's.

**Processes.** The Augmenter is opened lazily, once per process (the transform pickles without
it), with one ringaug thread inside a DataLoader worker (the workers are the parallelism) and the
package default elsewhere.
"""

from __future__ import annotations

import multiprocessing
import os
from typing import Any, Dict, Optional, Sequence, Tuple

import numpy as np
import torch.utils.data
from mmcv.transforms import BaseTransform
from mmdet3d.registry import HOOKS, TRANSFORMS
from mmdet3d.structures import LiDARInstance3DBoxes
from mmengine.hooks import Hook

from ._native import Augmenter

__all__ = ["RingAugEpochHook", "RingAugTransform", "WAYMO_CLASSES", "get_epoch", "set_epoch"]

#: ringaug's label order (= mmdet3d WaymoDataset.METAINFO['classes']).
WAYMO_CLASSES: Tuple[str, ...] = ("Car", "Pedestrian", "Cyclist")
#: mmdet3d's view order, = ringaug's camera order.
CAMS: Tuple[str, ...] = ("CAM_FRONT", "CAM_FRONT_LEFT", "CAM_FRONT_RIGHT", "CAM_SIDE_LEFT", "CAM_SIDE_RIGHT")

# The epoch, in shared memory allocated at import (so before any DataLoader worker is forked).
# One aligned 64-bit word written by the main process and only read by workers: no lock.
_EPOCH = multiprocessing.Value("q", 0, lock=False)
_IMPORTED_BY = os.getpid()


def set_epoch(epoch: int) -> None:
    """The epoch every RingAugTransform of this process and of its forked workers uses next."""
    _EPOCH.value = int(epoch)


def get_epoch() -> int:
    return int(_EPOCH.value)


def _in_worker() -> bool:
    return torch.utils.data.get_worker_info() is not None


def _current_epoch() -> int:
    if _IMPORTED_BY == os.getpid() and _in_worker():
        raise RuntimeError(
            "ringaug.mmdet3d was imported inside this DataLoader worker, so the worker was not forked "
            "from the process that imported it (start method spawn or forkserver) and cannot see the epoch "
            "RingAugEpochHook sets: use the fork start method (env_cfg.mp_cfg.mp_start_method='fork', "
            "mmdet3d's default)")
    return int(_EPOCH.value)


@TRANSFORMS.register_module()
class RingAugTransform(BaseTransform):
    """The frame's recomposed sample of the current epoch (see the module docstring).

    Args:
        db: the database folder (`ringaug build --out`) the train info file was exported from.
        seed: ringaug's augmentation seed (a sample is a pure function of db, settings, seed,
            epoch and frame; not of the worker, the order or the world size).
        size: "HxW" of every view (multiples of 32); None: the settings' `[export] size`.
        config: a settings file (TOML) overriding configs/default.toml, as `ringaug --config`.
        bgr: views in BGR (mmcv's convention and PETR's data preprocessor's, bgr_to_rgb=False);
            False gives RGB.
        classes: the config's `metainfo.classes`; ringaug's Car, Pedestrian, Cyclist are mapped
            by name into this order, classes it does not list are dropped. None: Car,
            Pedestrian, Cyclist.
    """

    def __init__(self, db: str, seed: int = 0, size: Optional[str] = None, config: Optional[str] = None,
                 bgr: bool = True, classes: Optional[Sequence[str]] = None) -> None:
        self.db = os.fspath(db)
        self.seed = int(seed)
        self.size = size
        self.config = None if config is None else os.fspath(config)
        self.bgr = bool(bgr)
        if isinstance(classes, str):
            raise TypeError(f"RingAugTransform: classes must be a list of names, not the string {classes!r}")
        self.classes = tuple(WAYMO_CLASSES if classes is None else (str(c) for c in classes))
        self._label_map = np.array([self.classes.index(c) if c in self.classes else -1 for c in WAYMO_CLASSES],
                                   dtype=np.int64)
        self._aug: Optional[Augmenter] = None
        self._pid: Optional[int] = None
        self._index: Dict[Tuple[str, int], int] = {}

    # The Augmenter belongs to the process that opened it: a copy (pickle, deepcopy) reopens it.
    def __getstate__(self) -> Dict[str, Any]:
        state = self.__dict__.copy()
        state.update(_aug=None, _pid=None, _index={})
        return state

    def augmenter(self) -> Augmenter:
        """This process's Augmenter (opened on first use in each process)."""
        if self._aug is None or self._pid != os.getpid():
            aug = Augmenter(self.db, config=self.config, size=self.size)
            self._index = {(str(c), int(t)): i for i, (c, t) in enumerate(aug.keys())}
            self._aug, self._pid = aug, os.getpid()
        return self._aug

    def index_of(self, context_name: str, timestamp: int) -> int:
        """The database index of a frame; KeyError naming it when the database lacks it."""
        self.augmenter()
        key = (str(context_name), int(timestamp))
        try:
            return self._index[key]
        except KeyError:
            raise KeyError(
                f"RingAugTransform: frame context_name={key[0]!r} timestamp={key[1]} is not in the database "
                f"{self.db} ({len(self._index)} frames); the train ann_file must be what `ringaug export "
                f"--split train` wrote for this database") from None

    def transform(self, results: dict) -> dict:
        for k in ("context_name", "timestamp"):
            if k not in results:
                raise KeyError(f"RingAugTransform: the info (sample_idx {results.get('sample_idx')}) has no "
                               f"{k!r}; the frame is found by (context_name, timestamp): use the info file "
                               "`ringaug export --split train` writes")
        box_type = results.get("box_type_3d", LiDARInstance3DBoxes)
        if box_type is not LiDARInstance3DBoxes:
            raise ValueError(f"RingAugTransform: box_type_3d is {getattr(box_type, '__name__', box_type)}; "
                             "ringaug's boxes are LiDAR boxes (set box_type_3d='LiDAR')")
        index = self.index_of(results["context_name"], results["timestamp"])
        epoch = _current_epoch()
        s = self.augmenter().sample(index, epoch, self.seed, bgr=self.bgr,
                                    num_threads=1 if _in_worker() else None)

        img = s["img"]
        n, h, w = img.shape[:3]
        cam2img = [m.copy() for m in s["cam2img"]]
        lidar2cam = [m.copy() for m in s["lidar2cam"]]
        lidar2img = [m.copy() for m in s["lidar2img"]]
        ours = np.asarray(s["gt_labels_3d"], dtype=np.int64)
        labels = self._label_map[ours]
        keep = labels >= 0
        boxes = np.asarray(s["gt_bboxes_3d"], dtype=np.float64).reshape(-1, 7)
        gt_boxes = LiDARInstance3DBoxes(boxes[keep], box_dim=7, origin=(0.5, 0.5, 0.0))
        gt_labels = labels[keep]

        results["img"] = [img[k] for k in range(n)]
        results["img_shape"] = results["ori_shape"] = results["pad_shape"] = (h, w)
        results["scale_factor"] = 1.0
        results["img_norm_cfg"] = dict(mean=np.zeros(3, dtype=np.float32), std=np.ones(3, dtype=np.float32),
                                       to_rgb=False)
        results["num_views"] = n
        results["num_ref_frames"] = 0
        results["cam2img"] = cam2img
        results["ori_cam2img"] = [m.copy() for m in cam2img]
        results["lidar2cam"] = lidar2cam
        results["lidar2img"] = lidar2img
        images = results.get("images")
        if isinstance(images, dict):
            for v, cam in enumerate(CAMS[:n]):
                if isinstance(images.get(cam), dict):
                    images[cam].update(height=h, width=w, cam2img=cam2img[v].tolist(),
                                       lidar2cam=lidar2cam[v].tolist(), lidar2img=lidar2img[v].tolist())

        results["gt_bboxes_3d"] = gt_boxes
        results["gt_labels_3d"] = gt_labels
        empty: Dict[str, np.ndarray] = dict(
            gt_bboxes=np.zeros((0, 4), dtype=np.float32), gt_bboxes_labels=np.zeros(0, dtype=np.int64),
            centers_2d=np.zeros((0, 2), dtype=np.float32), depths=np.zeros(0, dtype=np.float32))

        def ann_info() -> Dict[str, Any]:
            return dict(gt_bboxes_3d=gt_boxes.clone(), gt_labels_3d=gt_labels.copy(),
                        **{name: a.copy() for name, a in empty.items()})

        results["ann_info"] = ann_info()
        if "eval_ann_info" in results:
            results["eval_ann_info"] = ann_info()
        for name, a in empty.items():
            if name in results:
                results[name] = a
        results.pop("attr_labels", None)
        objects = s.get("objects") or [{}] * len(ours)
        results["instances"] = [
            {"bbox_3d": b.tolist(), "bbox_label_3d": int(lab), "inserted": bool(o.get("inserted", False))}
            for b, lab, o in zip(boxes, ours, objects)]
        results["ringaug"] = dict(epoch=epoch, index=index, seed=self.seed, frame=s.get("frame"),
                                  empty=s.get("empty"), rig=s.get("rig"))
        return results

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(db={self.db!r}, seed={self.seed}, size={self.size!r}, "
                f"config={self.config!r}, bgr={self.bgr}, classes={list(self.classes)!r})")


@HOOKS.register_module()
class RingAugEpochHook(Hook):
    """Writes `runner.epoch` where every RingAugTransform, in any forked worker, reads it.

    `before_train_epoch` runs in the main process before the epoch's DataLoader iterator exists,
    so no index of the epoch has reached a worker yet. `before_train` refuses what would make the
    epoch never arrive: an iteration-based loop (one mmengine "epoch" for the whole run: every
    pass would be epoch 0) and workers that are not forked.
    """

    priority = "NORMAL"

    def before_train(self, runner: Any) -> None:
        from mmengine.runner import IterBasedTrainLoop

        if isinstance(getattr(runner, "train_loop", None), IterBasedTrainLoop):
            raise RuntimeError("RingAugEpochHook needs an epoch-based train loop (train_cfg type "
                               "EpochBasedTrainLoop): under IterBasedTrainLoop the epoch never advances "
                               "and every pass over the data would be ringaug epoch 0")
        loader = getattr(runner, "train_dataloader", None)
        if getattr(loader, "num_workers", 0) > 0:
            ctx = getattr(loader, "multiprocessing_context", None)
            method = ctx.get_start_method() if ctx is not None else multiprocessing.get_start_method()
            if method != "fork":
                raise RuntimeError(f"RingAugEpochHook: DataLoader workers start by {method!r}; the epoch reaches "
                                   "them only when they are forked (env_cfg.mp_cfg.mp_start_method='fork')")

    def before_train_epoch(self, runner: Any) -> None:
        set_epoch(runner.epoch)
