"""ringaug: recomposed five-camera Waymo samples for PETR-style dataloaders.

`Augmenter(db)` opens a database written by `ringaug build`; `Augmenter.sample(index, epoch,
seed)` returns the sample `ringaug epochs` would write for that key, as numpy arrays (images
before JPEG encoding). Parallelism: inside DataLoader workers ringaug runs one thread (the
workers are the parallelism); `num_threads=` or `set_num_threads()` choose otherwise. Importing
ringaug does not import torch: `ringaug.torch` holds the torch dataset, `ringaug.mmdet3d` the
mmdetection3d transform and epoch hook (on-line recomposition in PETR's train pipeline).
"""

from __future__ import annotations

import os

from ._native import Augmenter, _quiesce, get_num_threads, set_num_threads

__all__ = ["Augmenter", "get_num_threads", "set_num_threads"]

# Fork with no ringaug threads alive: the parent drops its pool (rebuilt on its next call, about
# 150 µs); the child builds its own (the pid changed).
if hasattr(os, "register_at_fork"):
    os.register_at_fork(before=_quiesce)
