#!/usr/bin/env python3
"""Python-side speed of ringaug (a bench, not a test): run with the venv that has torch and the
`ringaug` package (tools/python-tests installs it into target/venv-mmdet3d):

    target/venv-mmdet3d/bin/python tools/python_bench.py --db DB --epochs-dir DIR [--samples 24] [--config C]
        [--start-method fork|spawn|forkserver]

DB is a database (`ringaug build`), DIR what `ringaug epochs --db DB --size 352x800` wrote from
it. Prints, in one run:
  * samples/s of a torch DataLoader over `ringaug.torch.RingDataset` (on-line recomposition) with
    0 and 2 workers, against the same loop over the pre-cached epoch's JPEGs decoded with PIL and
    with cv2 (when installed);
  * the return path of one sample: `Augmenter.sample` minus the Rust work, measured as
    `sample()` against `sample_into()` of the same key;
  * the memory of each DataLoader worker: its peak RSS, and at its last item its PSS (shared
    pages split between the processes that map them) and its private memory (the pages no other
    process maps: what the worker costs beyond the shared mappings; aim: at most 300 MB).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import time
from pathlib import Path

import numpy as np


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def memory() -> dict:
    """This process's peak RSS, PSS and private memory (MB; the last two from smaps_rollup)."""
    out = {"rss": rss_mb(), "pss": float("nan"), "private": float("nan")}
    try:
        with open("/proc/self/smaps_rollup") as f:
            kb = {k.rstrip(":"): int(v) for k, v, *_ in (line.split() for line in f if line[0].isupper())}
    except OSError:
        return out
    out["pss"] = kb.get("Pss", 0) / 1024
    out["private"] = (kb.get("Private_Clean", 0) + kb.get("Private_Dirty", 0)) / 1024
    return out


class JpegEpoch:
    """The pre-cached epoch's five JPEGs per sample, decoded (what a loader of `ringaug epochs`
    output does before mmdet3d's own transforms)."""

    def __init__(self, root: Path, decoder: str) -> None:
        self.root = root
        self.items = json.loads((root / "infos/epoch_000.json").read_text())["data_list"]
        self.decoder = decoder

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: int) -> dict:
        views = self.items[i]["images"].values()
        if self.decoder == "cv2":
            import cv2
            img = np.stack([cv2.imread(str(self.root / v["img_path"])) for v in views])
        else:
            from PIL import Image
            img = np.stack([np.asarray(Image.open(self.root / v["img_path"]).convert("RGB")) for v in views])
        return {"img": img, "mem": memory()}


def loop(ds, workers: int, n: int, start: str = "fork") -> tuple[float, dict]:
    import torch.utils.data

    keys = [i % len(ds) for i in range(n)]
    dl = torch.utils.data.DataLoader(ds, batch_size=None, sampler=keys, num_workers=workers,
                                     multiprocessing_context=start if workers else None)
    t0 = time.perf_counter()
    mems = []
    for item in dl:
        mems.append(item["mem"])
    rate = n / (time.perf_counter() - t0)
    # Peak RSS over the items; PSS and private memory of the last items (one per worker).
    last = mems[-max(workers, 1):]
    return rate, {"rss": max(m["rss"] for m in mems), "pss": max(m["pss"] for m in last),
                  "private": max(m["private"] for m in last)}


def mem_text(m: dict) -> str:
    return f"peak RSS {m['rss']:.0f} MB, PSS {m['pss']:.0f} MB, private {m['private']:.0f} MB per process"


class Ring:
    def __init__(self, db: str, config: str | None = None) -> None:
        from ringaug.torch import RingDataset
        self.ds = RingDataset(db, seed=0, config=config)

    def __len__(self) -> int:
        return len(self.ds)

    def __getitem__(self, i: int) -> dict:
        s = self.ds[(0, i)]
        return {"img": s["img"], "mem": memory()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--db", required=True)
    ap.add_argument("--epochs-dir", required=True, type=Path)
    ap.add_argument("--samples", type=int, default=24)
    ap.add_argument("--config", help="settings file (TOML) for the on-line loops")
    ap.add_argument("--start-method", default="fork", choices=["fork", "spawn", "forkserver"],
                    help="how the DataLoader starts its workers (spawn: each opens the database itself)")
    args = ap.parse_args()
    import ringaug

    print(f"{os.cpu_count()} CPUs; {args.samples} samples per loop; workers started by {args.start_method}")
    for workers in (0, 2):
        rate, mem = loop(Ring(args.db, args.config), workers, args.samples, args.start_method)
        print(f"RingDataset (on-line), {workers} workers: {rate:.2f} samples/s; {mem_text(mem)}")
        for dec in ("pil", "cv2"):
            try:
                rate_j, mem_j = loop(JpegEpoch(args.epochs_dir, dec), workers, args.samples, args.start_method)
            except ImportError:
                continue
            print(f"  pre-cached JPEGs ({dec}), {workers} workers: {rate_j:.2f} samples/s "
                  f"({rate_j / rate:.1f}x on-line); {mem_text(mem_j)}")
    aug = ringaug.Augmenter(args.db, config=args.config, num_threads=1)
    h, w = aug.size
    out = np.empty((5, h, w, 3), np.uint8)
    a, b = [], []
    for rep in range(7):
        for i in range(len(aug)):
            t0 = time.perf_counter()
            aug.sample(i, epoch=rep)
            t1 = time.perf_counter()
            aug.sample_into(out, i, epoch=rep)
            t2 = time.perf_counter()
            a.append(t1 - t0)
            b.append(t2 - t1)
    print(f"one sample, 1 thread: sample() median {statistics.median(a) * 1e3:.1f} ms, "
          f"sample_into() {statistics.median(b) * 1e3:.1f} ms (same keys; the difference is the return path)")


if __name__ == "__main__":
    main()
