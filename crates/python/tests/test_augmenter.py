"""ringaug's Python package against the CLI: same numbers, any worker count, fork and spawn, no hang.

Run by tools/python-tests (which installs the package into the mmdet3d venv, which has torch):
    RINGAUG_BIN=target/release/ringaug python -m pytest crates/python/tests
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import ringaug

BIN = os.environ.get("RINGAUG_BIN", str(Path(__file__).resolve().parents[3] / "target/release/ringaug"))
SIZE = "160x320"
CAMS = ["FRONT", "FRONT_LEFT", "FRONT_RIGHT", "SIDE_LEFT", "SIDE_RIGHT"]
KEYS = {"CAM_" + c: c for c in CAMS}


def run(*args: str) -> subprocess.CompletedProcess:
    r = subprocess.run([BIN, *args], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r


@pytest.fixture(scope="session")
def db(tmp_path_factory) -> Path:
    """A 3-frame synthetic segment rectified to 320 px."""
    d = tmp_path_factory.mktemp("ringaug")
    (d / "small.toml").write_text("[build]\nworking_width_px = 320\n")
    run("synth", "--out", str(d / "seg"), "--frames", "3", "--scale", "0.3", "--no-truth")
    run("--config", str(d / "small.toml"), "build", "--input", str(d / "seg"), "--out", str(d / "db"))
    return d / "db"


def digest(s: dict) -> str:
    h = hashlib.sha256()
    for k in ("img", "cam2img", "lidar2cam", "lidar2img", "gt_bboxes_3d", "gt_labels_3d"):
        h.update(np.ascontiguousarray(s[k]).tobytes())
    return h.hexdigest()


def test_sample_is_the_cli_sample_laid_out_and_the_epochs_info(db: Path, tmp_path: Path) -> None:
    from PIL import Image

    aug = ringaug.Augmenter(db, size=SIZE)
    assert len(aug) == 3 and aug.size == (160, 320)
    run("epochs", "--db", str(db), "--out", str(tmp_path / "ep"), "--epochs", "2", "--seed", "7", "--size", SIZE)
    infos = json.loads((tmp_path / "ep/infos/all_epochs.json").read_text())["data_list"]
    assert len(infos) >= 5
    for info in infos:
        e, i = info["ringaug"]["epoch"], info["ringaug"]["index"]
        s = aug.sample(i, epoch=e, seed=7)
        assert s["img"].shape == (5, 160, 320, 3) and s["img"].dtype == np.uint8
        # The info file's numbers, exactly.
        for k, cam in enumerate(KEYS):
            for m in ("cam2img", "lidar2cam", "lidar2img"):
                assert np.array_equal(s[m][k], np.array(info["images"][cam][m])), (e, i, cam, m)
        assert np.array_equal(s["gt_bboxes_3d"], np.array([x["bbox_3d"] for x in info["instances"]]).reshape(-1, 7))
        assert s["gt_labels_3d"].tolist() == [x["bbox_label_3d"] for x in info["instances"]]
        assert (s["context_name"], s["timestamp"]) == (info["context_name"], info["timestamp"])
        assert aug.keys()[i] == (info["context_name"], info["timestamp"])
        assert len(s["objects"]) == len(info["instances"])
        assert all((o["source"] is not None) == o["inserted"] for o in s["objects"])
        # The written JPEGs are these images, encoded.
        for k, cam in enumerate(KEYS):
            jpg = np.asarray(Image.open(tmp_path / "ep" / info["images"][cam]["img_path"]).convert("RGB"))
            assert np.abs(jpg.astype(int) - s["img"][k].astype(int)).mean() < 4.0, (e, i, cam)
        # `ringaug sample --png`, the moved rig re-rendered in the rows these views read: the same
        # pixels at the working resolution, cropped.
        png = tmp_path / f"png_{e}_{i}"
        meta = json.loads(run("sample", "--db", str(db), "--index", str(i), "--epoch", str(e), "--seed", "7",
                              "--rows-of", SIZE, "--json", "--png", str(png)).stdout)
        for k, c in enumerate(CAMS):
            full = np.asarray(Image.open(png / f"{c}.png").convert("RGB"))
            cy_full = meta["cameras"][k]["cam2img"][1][2]
            y0 = int(round(cy_full - s["cam2img"][k][1][2]))
            crop = full[y0:y0 + 160]
            assert np.array_equal(s["img"][k][: crop.shape[0]], crop), (e, i, c)
            assert not s["img"][k][crop.shape[0]:].any()


def test_a_front_only_rig_is_one_view_as_the_cli_writes_it(db: Path, tmp_path: Path) -> None:
    """The paper's Waymo-Mono setting: `[recompose] cameras = ["FRONT"]` gives (1, H, W, 3) samples
    whose numbers are those of `ringaug epochs --cameras FRONT`'s one-view infos."""
    mono = tmp_path / "mono.toml"
    mono.write_text('[recompose]\ncameras = ["FRONT"]\n')
    aug = ringaug.Augmenter(db, config=mono, size=SIZE)
    assert aug.cameras == ["FRONT"] and ringaug.Augmenter(db, size=SIZE).cameras == CAMS
    # The first axis follows the samples' (Waymo's) order, whatever the settings' order.
    two = tmp_path / "two.toml"
    two.write_text('[recompose]\ncameras = ["FRONT_RIGHT", "FRONT"]\n')
    pair = ringaug.Augmenter(db, config=two, size=SIZE)
    assert pair.cameras == ["FRONT", "FRONT_RIGHT"] and pair.sample(0, seed=7)["img"].shape[0] == 2
    run("epochs", "--db", str(db), "--out", str(tmp_path / "ep"), "--epochs", "1", "--seed", "7", "--size", SIZE,
        "--cameras", "FRONT")
    infos = json.loads((tmp_path / "ep/infos/all_epochs.json").read_text())["data_list"]
    assert infos
    for info in infos:
        assert list(info["images"]) == ["CAM_FRONT"]
        s = aug.sample(info["ringaug"]["index"], epoch=0, seed=7, depth=True)
        assert s["img"].shape == (1, 160, 320, 3) and s["depth"].shape == (1, 160, 320)
        for m in ("cam2img", "lidar2cam", "lidar2img"):
            assert s[m].shape == (1, 4, 4) and np.array_equal(s[m][0], np.array(info["images"]["CAM_FRONT"][m]))
        assert np.array_equal(s["gt_bboxes_3d"], np.array([x["bbox_3d"] for x in info["instances"]]).reshape(-1, 7))
    out = np.zeros((1, 160, 320, 3), np.uint8)
    aug.sample_into(out, 0, seed=7)
    assert np.array_equal(out, aug.sample(0, seed=7)["img"])
    with pytest.raises(ValueError, match=r"expected \(1, 160, 320, 3\)"):
        aug.sample_into(np.zeros((5, 160, 320, 3), np.uint8), 0)


def test_options_sample_into_bgr_pickle_and_errors(db: Path, tmp_path: Path) -> None:
    aug = ringaug.Augmenter(db, size=SIZE, num_threads=2)
    s = aug.sample(1, epoch=2, seed=3, depth=True, observed=True)
    assert s["depth"].shape == (5, 160, 320) and s["depth"].dtype == np.float32
    assert s["observed"].shape == (5, 160, 320) and s["observed"].dtype == np.bool_
    out = np.zeros((5, 160, 320, 3), np.uint8)
    rest = aug.sample_into(out, 1, epoch=2, seed=3, bgr=True, num_threads=1)
    assert np.array_equal(out, s["img"][..., ::-1])
    assert np.array_equal(rest["gt_bboxes_3d"], s["gt_bboxes_3d"]) and "img" not in rest
    again = pickle.loads(pickle.dumps(aug))
    assert digest(again.sample(1, epoch=2, seed=3)) == digest(s)
    with pytest.raises(ValueError, match="shape"):
        aug.sample_into(np.zeros((5, 10, 10, 3), np.uint8), 0)
    with pytest.raises(IndexError, match="out of range"):
        aug.sample(3)
    with pytest.raises(OSError, match="no-such-db"):
        ringaug.Augmenter(tmp_path / "no-such-db")
    bad = tmp_path / "bad.toml"
    bad.write_text("[recompose]\nr_empty = 2.0\n")
    with pytest.raises(ValueError, match="r_empty"):
        ringaug.Augmenter(db, config=bad)
    bad.write_text("[recompose]\nno_such_key = 1\n")
    with pytest.raises(ValueError, match="no_such_key"):
        ringaug.Augmenter(db, config=bad)
    with pytest.raises(ValueError, match="multiples of 32"):
        ringaug.Augmenter(db, size="100x320")


def _child_samples(aug_and_keys, q) -> None:
    aug, keys = aug_and_keys
    q.put([digest(aug.sample(i, epoch=e, seed=5, num_threads=t)) for (e, i, t) in keys])


def test_no_hang_in_a_forked_child_after_the_parent_used_both_pools(db: Path) -> None:
    aug = ringaug.Augmenter(db, size=SIZE)
    ringaug._native._touch_global_pool()  # rayon's global pool, which must never be used after fork
    want = [digest(aug.sample(i, epoch=1, seed=5, num_threads=2)) for i in range(3)]
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    keys = [(1, i, t) for i in range(3) for t in (1, 2)]
    p = ctx.Process(target=_child_samples, args=((aug, keys), q))
    p.start()
    p.join(timeout=120)
    hung = p.is_alive()
    if hung:
        p.kill()
    assert not hung, "the forked child hung"
    got = q.get(timeout=5)
    assert got == [want[i] for i in range(3) for _ in (1, 2)]


@pytest.mark.parametrize("context", ["fork", "spawn"])
def test_dataloader_results_do_not_depend_on_workers(db: Path, context: str) -> None:
    import torch.utils.data

    from ringaug.torch import EpochSampler, RingDataset

    ds = RingDataset(str(db), seed=11, size=SIZE)
    want = {(e, i): digest(ds[(e, i)]) for e in range(3) for i in range(len(ds))}
    for workers in (0, 1, 2, 3):
        sampler = EpochSampler(ds, shuffle=True, seed=1)
        dl = torch.utils.data.DataLoader(
            ds, batch_size=None, sampler=sampler, num_workers=workers,
            multiprocessing_context=context if workers else None, persistent_workers=workers > 0)
        got = {}
        for e in range(3):
            sampler.set_epoch(e)
            for item in dl:
                item = {k: (v.numpy() if hasattr(v, "numpy") else v) for k, v in item.items()}
                key = (int(item["epoch"]), int(item["index"]))
                assert key[0] == e, f"{context} workers={workers}: epoch {key[0]} in epoch {e}"
                got[key] = digest(item)
        assert got == want, f"{context} workers={workers}"


def test_clips_are_the_epochs_clips_and_a_temporal_loader_sees_the_world_hold_still(db: Path, tmp_path: Path) -> None:
    from ringaug.torch import ClipDataset, EpochSampler

    run("epochs", "--db", str(db), "--out", str(tmp_path / "ep"), "--epochs", "2", "--seed", "4", "--size", SIZE,
        "--clip-len", "3")
    infos = json.loads((tmp_path / "ep/infos/all_epochs.json").read_text())["data_list"]
    ds = ClipDataset(str(db), seed=4, size=SIZE, clip_len=3)
    assert len(ds) == 1 and ds.augmenter.clip_len == 3 and len(infos) == 2 * 3
    # A minimal temporal pipeline, as StreamPETR's consumes its infos: frames grouped by scene token,
    # followed from the one without `prev` along `next`; each frame's ego pose; the previous frame's
    # boxes carried into the current ego frame by the relative pose (ego_k ← global ← ego_{k-1}).
    by_token = {i["token"]: i for i in infos}
    scenes = sorted({i["scene_token"] for i in infos})
    assert len(scenes) == 2
    checked = 0
    for scene in scenes:
        first = [i for i in infos if i["scene_token"] == scene and i["prev"] == ""]
        assert len(first) == 1
        chain = [first[0]]
        while chain[-1]["next"]:
            chain.append(by_token[chain[-1]["next"]])
        assert [c["frame_idx"] for c in chain] == [0, 1, 2]
        assert [c["timestamp"] for c in chain] == sorted(c["timestamp"] for c in chain)
        epoch = chain[0]["ringaug"]["epoch"]
        frames = ds[(epoch, 0)]
        assert len(frames) == 3
        for prev, cur, f in zip([None] + chain[:-1], chain, frames):
            # ClipDataset gives what `ringaug epochs --clip-len` wrote.
            assert np.array_equal(f["ego2global"], np.array(cur["ego2global"]))
            assert np.array_equal(f["gt_bboxes_3d"], np.array([x["bbox_3d"] for x in cur["instances"]]).reshape(-1, 7))
            assert f["instance_ids"].tolist() == [x["instance_id"] for x in cur["instances"]]
            assert f["scene_token"] == scene and f["timestamp"] == cur["timestamp"]
            if prev is None:
                continue
            cur_from_prev = np.linalg.inv(np.array(cur["ego2global"])) @ np.array(prev["ego2global"])
            dt = (cur["timestamp"] - prev["timestamp"]) * 1e-6
            now = {x["instance_id"]: x for x in cur["instances"] if x["inserted"]}
            for x in prev["instances"]:
                if not x["inserted"] or x["instance_id"] not in now:
                    continue
                # The box's bottom centre carried over, plus its own motion over dt (the velocity label
                # of the previous frame, in its ego frame, turned into the current one).
                c = cur_from_prev @ np.array([*x["bbox_3d"][:3], 1.0])
                v = cur_from_prev[:3, :3] @ np.array([*x["velocity"], 0.0])
                want = np.array(now[x["instance_id"]]["bbox_3d"][:3])
                assert np.abs(c[:2] + v[:2] * dt - want[:2]).max() < 0.02, (scene, x["track_id"])
                checked += 1
    assert checked >= 5, checked
    # A pure function of (seed, epoch, clip): again, in another order, and through a DataLoader.
    again = ds[(1, 0)]
    assert [digest(a) for a in again] == [digest(b) for b in ds[(1, 0)]]
    loader = torch_loader(ds, EpochSampler(ds))
    assert [digest(f) for f in next(iter(loader))] == [digest(f) for f in ds[(0, 0)]]
    with pytest.raises(IndexError, match="clip 1 is out of range"):
        ds.augmenter.clip(1)
    assert pickle.loads(pickle.dumps(ds.augmenter)).clip_len == 3


def torch_loader(ds, sampler):
    import torch.utils.data

    return torch.utils.data.DataLoader(ds, sampler=sampler, batch_size=None, num_workers=1)


def test_import_does_not_import_torch_and_stubs_match() -> None:
    r = subprocess.run([sys.executable, "-c", "import ringaug, sys; assert 'torch' not in sys.modules"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    r = subprocess.run([sys.executable, "-m", "mypy.stubtest", "ringaug._native"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
