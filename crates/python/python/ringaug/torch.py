"""A torch `Dataset` over ringaug samples (imports torch; `import ringaug` alone does not).

Items are a pure function of (seed, epoch, index): the epoch travels with the index through the
sampler (`EpochSampler` yields `(epoch, index)` keys), so persistent workers, which never see a
`set_epoch` made in the main process, still produce the right epoch; no output depends on the
number of workers or on torch's worker seeds.
"""

from __future__ import annotations

from typing import Any, Iterator, Optional, Sequence, Tuple, Union

import numpy as np
import torch
import torch.utils.data

from ._native import Augmenter

Key = Union[int, Tuple[int, int]]


class RingDataset(torch.utils.data.Dataset):
    """`dataset[(epoch, index)]` (or `dataset[index]` for epoch 0) is `Augmenter.sample`."""

    def __init__(self, db: str, seed: int = 0, config: Optional[str] = None, size: Optional[str] = None,
                 bgr: bool = False, depth: bool = False, observed: bool = False) -> None:
        self.augmenter = Augmenter(db, config=config, size=size)
        self.seed, self.bgr, self.depth, self.observed = seed, bgr, depth, observed

    def __len__(self) -> int:
        return len(self.augmenter)

    def __getitem__(self, key: Key) -> dict[str, Any]:
        epoch, index = key if isinstance(key, tuple) else (0, key)
        # Inside a DataLoader worker the workers are the parallelism: one thread each.
        threads = 1 if torch.utils.data.get_worker_info() is not None else None
        s = self.augmenter.sample(int(index), int(epoch), self.seed, bgr=self.bgr, depth=self.depth,
                                  observed=self.observed, num_threads=threads)
        s["epoch"], s["index"] = int(epoch), int(index)
        return s


class ClipDataset(torch.utils.data.Dataset):
    """`dataset[(epoch, clip)]` (or `dataset[clip]` for epoch 0) is `Augmenter.clip`: a clip of
    `clip_len` consecutive frames of one segment recomposed together, as a list of samples in
    time order (each with `ego2global`, `frame_idx`, `scene_token`, `instance_ids`, `track_ids`,
    `velocities`), for temporal detectors (StreamPETR, PETRv2). `len` is the clips of an epoch;
    `EpochSampler` serves it as it serves `RingDataset`."""

    def __init__(self, db: str, seed: int = 0, config: Optional[str] = None, size: Optional[str] = None,
                 clip_len: Optional[int] = None, bgr: bool = False, depth: bool = False,
                 observed: bool = False) -> None:
        self.augmenter = Augmenter(db, config=config, size=size, clip_len=clip_len)
        self.seed, self.bgr, self.depth, self.observed = seed, bgr, depth, observed

    def __len__(self) -> int:
        return self.augmenter.num_clips

    def __getitem__(self, key: Key) -> list[dict[str, Any]]:
        epoch, clip = key if isinstance(key, tuple) else (0, key)
        threads = 1 if torch.utils.data.get_worker_info() is not None else None
        frames = self.augmenter.clip(int(clip), int(epoch), self.seed, bgr=self.bgr, depth=self.depth,
                                     observed=self.observed, num_threads=threads)
        for f in frames:
            f["epoch"], f["clip"] = int(epoch), int(clip)
        return frames


class EpochSampler(torch.utils.data.Sampler):
    """Yields `(epoch, index)`; `set_epoch` (called in the main process, as mmengine and DDP do)
    changes the epoch of the next iteration. `shuffle` draws the order from (seed, epoch)."""

    def __init__(self, dataset: Sequence[Any], shuffle: bool = False, seed: int = 0) -> None:
        self.n, self.shuffle, self.seed, self.epoch = len(dataset), shuffle, seed, 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return self.n

    def __iter__(self) -> Iterator[Tuple[int, int]]:
        order = np.arange(self.n)
        if self.shuffle:
            order = np.random.default_rng([self.seed, self.epoch]).permutation(self.n)
        return iter([(self.epoch, int(i)) for i in order])


def collate(items: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Stack images and matrices; boxes, labels and provenance stay per sample (ragged)."""
    out: dict[str, Any] = {}
    for k in items[0]:
        vals = [it[k] for it in items]
        if k in ("img", "cam2img", "lidar2cam", "lidar2img", "depth", "observed"):
            out[k] = torch.from_numpy(np.stack(vals))
        elif isinstance(vals[0], np.ndarray):
            out[k] = [torch.from_numpy(v) for v in vals]
        else:
            out[k] = vals
    return out
