"""Stubs of ringaug._native (hand-written; checked by `python -m mypy.stubtest ringaug._native`)."""

from os import PathLike
from typing import Any, final

import numpy as np
import numpy.typing as npt

__all__ = ["Augmenter", "get_num_threads", "set_num_threads", "_quiesce", "_touch_global_pool"]

@final
class Augmenter:
    def __new__(
        cls,
        db: str | PathLike[str],
        config: str | PathLike[str] | None = None,
        num_threads: int | None = None,
        size: str | None = None,
        clip_len: int | None = None,
    ) -> Augmenter: ...
    def __len__(self) -> int: ...
    def keys(self) -> list[tuple[str, int]]: ...
    @property
    def size(self) -> tuple[int, int]: ...
    @property
    def db(self) -> str: ...
    @property
    def cameras(self) -> list[str]: ...
    @property
    def num_clips(self) -> int: ...
    @property
    def clip_len(self) -> int: ...
    def __reduce__(self) -> tuple[Any, tuple[str, str | None, int | None, str, int | None]]: ...
    def clip(
        self,
        clip: int,
        epoch: int = 0,
        seed: int = 0,
        *,
        bgr: bool = False,
        depth: bool = False,
        observed: bool = False,
        num_threads: int | None = None,
    ) -> list[dict[str, Any]]: ...
    def sample(
        self,
        index: int,
        epoch: int = 0,
        seed: int = 0,
        *,
        bgr: bool = False,
        depth: bool = False,
        observed: bool = False,
        num_threads: int | None = None,
    ) -> dict[str, Any]: ...
    def sample_into(
        self,
        out: npt.NDArray[np.uint8],
        index: int,
        epoch: int = 0,
        seed: int = 0,
        *,
        bgr: bool = False,
        depth: bool = False,
        observed: bool = False,
        num_threads: int | None = None,
    ) -> dict[str, Any]: ...

def set_num_threads(n: int | None = None) -> None: ...
def get_num_threads() -> int: ...
def _quiesce() -> None: ...
def _touch_global_pool() -> int: ...
