"""ringaug.mmdet3d (RingAugTransform, RingAugEpochHook) in mmdet3d 1.4 and a real mmengine Runner.

Run by tools/python-tests in the mmdet3d venv; skipped where mmdet3d is not installed. The
pipeline-level comparison with Augmenter.sample over epochs and workers is tools/mmdet3d_check.py
check e; here: import isolation, errors, the class mapping, the hook's refusals, a spawned worker,
and two epochs of a real EpochBasedTrainLoop with persistent workers.
"""

from __future__ import annotations

import copy
import hashlib
import multiprocessing as mp
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

import ringaug

pytest.importorskip("mmdet3d")

REPO = Path(__file__).resolve().parents[3]
BIN = os.environ.get("RINGAUG_BIN", str(REPO / "target/release/ringaug"))
ONLINE = REPO / "configs/mmdet3d/petr_waymo_ringaug_online.py"
SIZE = "160x320"
SEED = 3


def run(*args: str) -> None:
    r = subprocess.run([BIN, *args], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> tuple[Path, Path]:
    """A 3-frame synthetic database (320 px) and its `ringaug export --split train`."""
    d = tmp_path_factory.mktemp("ringaug_mmdet3d")
    (d / "small.toml").write_text("[build]\nworking_width_px = 320\n")
    run("synth", "--out", str(d / "seg"), "--frames", "3", "--scale", "0.3", "--no-truth")
    run("--config", str(d / "small.toml"), "build", "--input", str(d / "seg"), "--out", str(d / "db"))
    run("export", "--db", str(d / "db"), "--out", str(d / "train"), "--split", "train", "--size", SIZE)
    return d / "db", d / "train"


def dataset_cfg(db: Path, train: Path):
    from mmengine import Config

    cfg = Config.fromfile(str(ONLINE), import_custom_modules=False)
    ds = copy.deepcopy(cfg.train_dataloader.dataset)
    ds.data_root = str(train) + "/"
    ds.pipeline[0].update(db=str(db), seed=SEED, size=SIZE)
    return cfg, ds


def digest(img) -> str:
    return hashlib.sha256(np.ascontiguousarray(img).tobytes()).hexdigest()


def test_import_ringaug_alone_imports_neither_mmdet3d_nor_torch() -> None:
    code = ("import ringaug, sys; bad = [m for m in ('torch', 'mmdet3d', 'mmengine', 'ringaug.mmdet3d') "
            "if m in sys.modules]; assert not bad, bad")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


def test_transform_results_errors_and_class_mapping(data: tuple[Path, Path]) -> None:
    from mmdet3d.registry import DATASETS, TRANSFORMS
    from mmdet3d.structures import LiDARInstance3DBoxes
    from mmdet3d.utils import register_all_modules

    import ringaug.mmdet3d as rm

    register_all_modules()
    db, train = data
    _, ds_cfg = dataset_cfg(db, train)
    ds = DATASETS.build(ds_cfg)
    aug = ringaug.Augmenter(db, size=SIZE)
    info = ds.get_data_info(1)
    i = aug.keys().index((info["context_name"], info["timestamp"]))
    rm.set_epoch(2)
    try:
        t = TRANSFORMS.build(dict(type="RingAugTransform", db=str(db), seed=SEED, size=SIZE))
        r = t(copy.deepcopy(info))
        s = aug.sample(i, 2, SEED, bgr=True)
    finally:
        rm.set_epoch(0)
    assert len(r["img"]) == 5 and all(v.shape == (160, 320, 3) and v.dtype == np.uint8 for v in r["img"])
    assert np.array_equal(np.stack(r["img"]), s["img"])
    assert r["img_shape"] == r["ori_shape"] == r["pad_shape"] == (160, 320)
    assert r["num_views"] == 5 and r["scale_factor"] == 1.0
    for k in ("cam2img", "lidar2cam", "lidar2img"):
        assert isinstance(r[k], list) and np.array_equal(np.stack(r[k]), s[k])
    assert isinstance(r["gt_bboxes_3d"], LiDARInstance3DBoxes) and r["gt_labels_3d"].dtype == np.int64
    assert np.allclose(r["gt_bboxes_3d"].tensor.numpy(), s["gt_bboxes_3d"].astype(np.float32))
    assert np.array_equal(r["gt_labels_3d"], s["gt_labels_3d"])
    # Nothing of the raw frame's annotations is left.
    assert np.array_equal(r["ann_info"]["gt_labels_3d"], s["gt_labels_3d"])
    assert len(r["ann_info"]["gt_bboxes_3d"]) == len(s["gt_labels_3d"]) == len(r["instances"])
    assert r["ringaug"]["epoch"] == 2 and r["ringaug"]["index"] == i
    assert (r["context_name"], r["timestamp"]) == (info["context_name"], info["timestamp"])
    assert np.array_equal(np.array(r["images"]["CAM_SIDE_LEFT"]["cam2img"]), s["cam2img"][3])
    # Epoch 0 again (set_epoch(0) above), RGB on request.
    s0 = aug.sample(i, 0, SEED)
    r_rgb = rm.RingAugTransform(db=str(db), seed=SEED, size=SIZE, bgr=False)(copy.deepcopy(info))
    assert np.array_equal(np.stack(r_rgb["img"]), s0["img"]) and not np.array_equal(s0["img"], s["img"][..., ::-1])
    # Another class order; Cyclist not listed: dropped.
    r2 = rm.RingAugTransform(db=str(db), seed=SEED, size=SIZE, classes=["Pedestrian", "Car"])(copy.deepcopy(info))
    want = np.array([{0: 1, 1: 0}[x] for x in s0["gt_labels_3d"] if x != 2], dtype=np.int64)
    assert np.array_equal(r2["gt_labels_3d"], want) and len(r2["gt_bboxes_3d"]) == len(want)
    # Errors name what is wrong.
    with pytest.raises(KeyError, match="no-such-segment"):
        t(dict(info, context_name="no-such-segment"))
    with pytest.raises(KeyError, match="context_name"):
        t({k: v for k, v in info.items() if k != "context_name"})
    with pytest.raises(TypeError, match="list of names"):
        rm.RingAugTransform(db=str(db), classes="Car")


def test_hook_sets_the_epoch_and_refuses_what_would_lose_it() -> None:
    from mmengine.runner import IterBasedTrainLoop

    import ringaug.mmdet3d as rm

    hook = rm.RingAugEpochHook()
    hook.before_train_epoch(SimpleNamespace(epoch=7))
    assert rm.get_epoch() == 7
    rm.set_epoch(0)
    with pytest.raises(RuntimeError, match="epoch-based"):
        hook.before_train(SimpleNamespace(train_loop=object.__new__(IterBasedTrainLoop), train_dataloader=None))
    spawned = SimpleNamespace(num_workers=2, multiprocessing_context=mp.get_context("spawn"))
    with pytest.raises(RuntimeError, match="fork"):
        hook.before_train(SimpleNamespace(train_loop=None, train_dataloader=spawned))
    forked = SimpleNamespace(num_workers=2, multiprocessing_context=mp.get_context("fork"))
    hook.before_train(SimpleNamespace(train_loop=None, train_dataloader=forked))


class _Frames:
    """The transform over plain info dicts (a torch map-style dataset, picklable for spawn)."""

    def __init__(self, transform, infos: list) -> None:
        self.transform, self.infos = transform, infos

    def __len__(self) -> int:
        return len(self.infos)

    def __getitem__(self, i: int) -> str:
        return digest(np.stack(self.transform(copy.deepcopy(self.infos[i]))["img"]))


def test_a_spawned_worker_refuses_instead_of_training_epoch_0(data: tuple[Path, Path]) -> None:
    import torch.utils.data
    from mmdet3d.registry import DATASETS
    from mmdet3d.utils import register_all_modules

    import ringaug.mmdet3d as rm

    register_all_modules()
    db, train = data
    _, ds_cfg = dataset_cfg(db, train)
    ds = DATASETS.build(ds_cfg)
    infos = [ds.get_data_info(i) for i in range(len(ds))]
    frames = _Frames(rm.RingAugTransform(db=str(db), seed=SEED, size=SIZE), infos)
    forked = torch.utils.data.DataLoader(frames, batch_size=None, num_workers=1, multiprocessing_context="fork")
    assert list(forked) == [frames[i] for i in range(len(frames))]
    spawned = torch.utils.data.DataLoader(frames, batch_size=None, num_workers=1, multiprocessing_context="spawn")
    with pytest.raises(RuntimeError, match="fork"):
        list(spawned)


def test_runner_two_epochs_with_persistent_workers(data: tuple[Path, Path], tmp_path: Path) -> None:
    """A real EpochBasedTrainLoop: each epoch's samples, made in two persistent workers, are
    Augmenter.sample of that epoch."""
    import torch
    from mmengine.logging import MessageHub
    from mmengine.model import BaseModel
    from mmengine.runner import Runner

    import ringaug.mmdet3d  # noqa: F401  (registers the transform and the hook)

    class Recorder(BaseModel):
        def __init__(self) -> None:
            super().__init__()
            self.w = torch.nn.Parameter(torch.zeros(1))
            self.seen: list = []

        def forward(self, inputs, data_samples=None, mode="tensor"):
            epoch = MessageHub.get_current_instance().get_info("epoch")
            for img, sample in zip(inputs["img"], data_samples):
                m = sample.metainfo
                self.seen.append((epoch, m["context_name"], m["timestamp"], digest(img.permute(0, 2, 3, 1).numpy())))
            return {"loss": self.w.sum() * 0.0}

    db, train = data
    _, ds_cfg = dataset_cfg(db, train)
    model = Recorder()
    runner = Runner(
        model=model, work_dir=str(tmp_path / "work"), default_scope="mmdet3d",
        train_dataloader=dict(dataset=ds_cfg, sampler=dict(type="DefaultSampler", shuffle=True), batch_size=1,
                              num_workers=2, persistent_workers=True),
        train_cfg=dict(by_epoch=True, max_epochs=2), optim_wrapper=dict(optimizer=dict(type="SGD", lr=0.0)),
        custom_hooks=[dict(type="RingAugEpochHook")], default_hooks=dict(checkpoint=None),
        env_cfg=dict(mp_cfg=dict(mp_start_method="fork")), randomness=dict(seed=1), log_level="WARNING")
    runner.train()
    aug = ringaug.Augmenter(db, size=SIZE)
    keys = aug.keys()
    want = {(e, keys[i][0], keys[i][1], digest(aug.sample(i, e, SEED, bgr=True)["img"]))
            for e in range(2) for i in range(len(aug))}
    assert len(model.seen) == 2 * len(aug)
    assert set(model.seen) == want
