"""One training run and the predictions of a checkpoint."""

from __future__ import annotations

import json
import math
import os
import subprocess
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch

from . import model as M
from .data import InfoSet, Stream, fit_view, petr_augment


def set_determinism(seed: int, threads: int) -> None:
    torch.manual_seed(seed)
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(True)


def batch_targets(samples: list[dict[str, Any]]) -> dict[str, torch.Tensor]:
    out: dict[str, list[np.ndarray]] = {"hm": [], "ind": [], "reg": [], "mask": []}
    for s in samples:
        h, w = s["img"].shape[1:3]
        for k, e in zip(s["cam2img"], s["lidar2cam"]):
            t = M.view_targets(s["boxes"], s["labels"], k, e, h, w)
            for key in out:
                out[key].append(t[key])
    return {k: torch.from_numpy(np.stack(v)) for k, v in out.items()}


def batch_input(samples: list[dict[str, Any]], blank: bool) -> torch.Tensor:
    img = torch.from_numpy(np.concatenate([s["img"] for s in samples]))
    if blank:
        img = torch.zeros_like(img)
    k = torch.from_numpy(np.concatenate([s["cam2img"] for s in samples]))
    return M.network_input(img, k)


def lr_at(step: int, steps: int, lr: float, warmup: int) -> float:
    if step < warmup:
        return lr * (step + 1) / warmup
    t = (step - warmup) / max(1, steps - warmup)
    return lr * 0.5 * (1 + math.cos(math.pi * t))


def train(streams: list[tuple[int, Stream]], cfg: dict[str, Any], seed: int, augment: dict[str, Any] | None,
          blank: bool, out_dir: Path, size_hw: tuple[int, int], log: Callable[[str], None]) -> dict[str, Any]:
    """Train for cfg['steps'] optimiser steps: `streams` lists (first step, stream): each stream
    feeds the steps from its first step on (the sparse regime's two stages). Writes
    out_dir/model.pt, settings.json and loss.json; returns the run's figures."""
    set_determinism(seed, cfg["threads"])
    net = M.ViewNet(cfg["width"])
    opt = torch.optim.AdamW(net.parameters(), lr=cfg["lr"], weight_decay=cfg["weight_decay"])
    rng = np.random.default_rng([seed, 7])
    steps, bsz = cfg["steps"], cfg["batch"]
    losses: list[dict[str, float]] = []
    t_data = t_step = 0.0
    t0 = time.perf_counter()
    it = None
    current = -1
    for step in range(steps):
        stage = max(i for i, (first, _) in enumerate(streams) if first <= step)
        if stage != current:
            it, current = iter(streams[stage][1]), stage
        a = time.perf_counter()
        samples = []
        for _ in range(bsz):
            s_set, i = next(it)
            s = s_set.load(i)
            if augment is not None:
                s = petr_augment(s, rng, **augment)
            samples.append(s)
        x = batch_input(samples, blank)
        tg = batch_targets(samples)
        b = time.perf_counter()
        for g in opt.param_groups:
            g["lr"] = lr_at(step, steps, cfg["lr"], cfg["warmup"])
        net.train()
        out = net(x)
        loss, parts = M.loss_of(out, tg)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 10.0)
        opt.step()
        c = time.perf_counter()
        t_data += b - a
        t_step += c - b
        losses.append({"step": step, "loss": float(loss), **parts})
        if step % 50 == 0 or step == steps - 1:
            log(f"    step {step:4d}/{steps}  loss {float(loss):.3f}  (hm {parts['hm']:.3f} depth {parts['depth']:.3f})")
    seconds = time.perf_counter() - t0
    out_dir.mkdir(parents=True, exist_ok=True)
    settings = {"train": cfg, "seed": seed, "blank": blank, "augment": augment, "size": list(size_hw),
                "model": {"kind": "per-view CenterNet", "width": cfg["width"], "stride": M.STRIDE}}
    tmp = out_dir / "model.pt.tmp"
    torch.save({"state_dict": net.state_dict(), "settings": settings}, tmp)
    os.replace(tmp, out_dir / "model.pt")
    write_json(out_dir / "settings.json", settings)
    write_json(out_dir / "loss.json", losses)
    return {"seconds": seconds, "data_seconds": t_data, "step_seconds": t_step,
            "samples_per_s_consumed": steps * bsz / max(t_step, 1e-9),
            "samples_per_s_loaded": steps * bsz / max(t_data, 1e-9), "steps": steps,
            "final_loss": float(np.mean([l["loss"] for l in losses[-20:]]))}


def load_checkpoint(path: Path) -> tuple[M.ViewNet, dict[str, Any]]:
    ck = torch.load(path, map_location="cpu")
    settings = ck["settings"]
    net = M.ViewNet(settings["model"]["width"])
    net.load_state_dict(ck["state_dict"])
    net.eval()
    return net, settings


@torch.no_grad()
def predict_set(net: M.ViewNet, settings: dict[str, Any], val: InfoSet) -> list[dict[str, Any]]:
    """Predictions for every frame of an export, in export-preds' JSON form."""
    torch.set_num_threads(settings["train"]["threads"])
    torch.use_deterministic_algorithms(True)
    hw = tuple(settings["size"])
    frames, per_frame = [], []
    for i in range(len(val)):
        s = val.load(i)
        imgs, ks = zip(*(fit_view(im, k, hw) for im, k in zip(s["img"], s["cam2img"])))
        img, k = np.stack(imgs), np.stack(ks)
        if settings.get("blank"):
            img = np.zeros_like(img)
        out = net(M.network_input(torch.from_numpy(img), torch.from_numpy(k))).numpy()
        dets = []
        for o, kk, e in zip(out, k, s["lidar2cam"]):
            dets += M.decode_view(o, kk, e)
        frames.append(s)
        per_frame.append(M.merge_views(dets))
    return M.to_results(frames, per_frame)


def oracle_predictions(val: InfoSet) -> list[dict[str, Any]]:
    """The ground truth encoded as a perfect head's maps and decoded like the model's: a check
    that the targets, the lifting and the merge are right (it must score about 1)."""
    frames, per_frame = [], []
    for i in range(len(val)):
        s = val.load(i)
        h, w = s["img"].shape[1:3]
        dets = []
        for k, e in zip(s["cam2img"], s["lidar2cam"]):
            t = M.view_targets(s["boxes"], s["labels"], k, e, h, w)
            dets += M.decode_view(M.encode_oracle(t), k, e)
        frames.append(s)
        per_frame.append(M.merge_views(dets))
    return M.to_results(frames, per_frame)


def mean_box_predictions(train_sets: list[InfoSet], val: InfoSet) -> list[dict[str, Any]]:
    """The trivial predictor: per class its mean training box at its mean position, in every frame."""
    acc: dict[int, list[np.ndarray]] = {}
    for s_set in train_sets:
        for d in s_set.data:
            for x in d.get("instances", []):
                acc.setdefault(int(x["bbox_label_3d"]), []).append(np.asarray(x["bbox_3d"], np.float64))
    boxes = []
    for c, bs in sorted(acc.items()):
        b = np.mean(bs, 0)
        yaw = math.atan2(np.mean([math.sin(v[6]) for v in bs]), np.mean([math.cos(v[6]) for v in bs]))
        boxes.append((0.5, c, [*map(float, b[:6]), yaw]))
    frames = [val.data[i] for i in range(len(val))]
    return M.to_results(frames, [boxes for _ in frames])


def write_json(path: Path, obj: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as f:
        json.dump(obj, f, indent=1)
    os.replace(tmp, path)


def evaluate(bin_: str, export: Path, results: list[dict[str, Any]], out_json: Path) -> dict[str, Any]:
    """Predictions → `ringaug export-preds` → `ringaug eval --json` against the export's truth."""
    raw = out_json.with_name(out_json.stem + "_mmdet3d.json")
    write_json(raw, results)
    run([bin_, "export-preds", "--infos", str(export / "infos" / "val.json"), "--pred", str(raw),
         "--out", str(out_json)])
    rep = subprocess.run([bin_, "eval", "--gt", str(export / "gt_nuscenes.json"), "--pred", str(out_json),
                          "--rig", str(export / "rig.json"), "--json"], check=True, capture_output=True,
                         text=True)
    return json.loads(rep.stdout)


def run(cmd: list[str]) -> None:
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit(f"downstream: {' '.join(cmd)} failed ({p.returncode}):\n{p.stderr[-4000:]}")
