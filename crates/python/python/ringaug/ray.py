"""Ray Data driver for the ringaug CLI: `ringaug build` over segments and `ringaug epochs` over
shards, each item run by an actor of a fixed pool as a `ringaug` subprocess (imports ray;
`import ringaug` alone does not).

    import ringaug.ray
    ringaug.ray.build(["/data/waymo/training"], "/data/db/train", num_actors=8, num_cpus=1)
    ringaug.ray.epochs("/data/db/train", "/data/epochs", 24, seed=0, num_actors=8, num_cpus=1)

How it runs: `ray.data.from_items` makes one block per item (a segment file, or a shard `I/N`),
`map_batches` sends them one at a time (`batch_size=1`) to a fixed actor pool
(`compute=ray.data.ActorPoolStrategy(size=num_actors)`, `num_cpus` per actor, one task in flight
per actor), and each actor runs the CLI with `--jobs 1`: one thread per actor, so `num_actors`
actors keep `num_actors` cores busy; give each actor `num_cpus=1` on a real cluster (the default
0.5 lets two actors and Ray Data's own read task share the 2 cores of a small machine without the
resource deadlock of one CPU each). The outputs are the CLI's, byte for byte: builds of several
segments into one database are safe in parallel (the manifest is updated under a file lock) and
give the database of one `ringaug build`; shards of one epochs folder give, after
`ringaug epochs --merge`, the files of a single run (only `shards/*` and the manifest's `shards`
differ).

The binary: the `binary=` argument, else `$RINGAUG_BIN`, else `ringaug` on the worker's PATH
(resolved in each actor, so on a cluster it must exist at that path on every node). Paths are
made absolute on the driver; on a cluster they must name one shared file system seen alike by
every node. A failed item does not stop the others (like `ringaug build`, which reports a bad
segment and builds the rest); once all are done, `CLIError` is raised with each failure's command,
exit code and stderr.

Ray: `ray.init(address=address, **init_kwargs)` is called only if Ray is not initialised yet;
`address=None` starts a local Ray on this machine, `address="auto"` or `"ray://head:10001"` joins
a cluster. The final steps (`ringaug db info`, `ringaug epochs --merge`) run as Ray tasks too, so
the driver itself needs neither the binary nor the shared folders.

Caveat for several machines on one epochs folder: a starting shard deletes the temporaries
(`.NAME.tmp-PID`) whose PID is not alive *on its own host*, which can include another host's
in-flight files; that shard then fails (nothing is corrupted: no partial file is ever renamed
into place) and a rerun resumes it.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
from typing import Any, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import ray
import ray.data

__all__ = ["CLIError", "build", "epochs", "samples", "find_binary"]

PathLike = Union[str, "os.PathLike[str]"]

# How much of a failed command's stderr an error message quotes (its tail; the rest is progress).
STDERR_TAIL = 4000


class CLIError(RuntimeError):
    """One or more `ringaug` commands failed. `failures`: one dict per failed command with
    `item` (the segment or shard), `cmd` (argv), `returncode` (-1: it could not start or timed
    out) and `stderr`; the message quotes each stderr's tail."""

    def __init__(self, what: str, failures: List[Dict[str, Any]]) -> None:
        self.failures = failures
        lines = [f"{what}: {len(failures)} command(s) failed"]
        for f in failures:
            lines.append(f"--- {f['item']}: exit {f['returncode']}: {' '.join(map(str, f['cmd']))}")
            lines.append(str(f["stderr"])[-STDERR_TAIL:].rstrip())
        super().__init__("\n".join(lines))


def find_binary(binary: Optional[PathLike] = None) -> str:
    """The CLI: `binary`, else `$RINGAUG_BIN`, else `ringaug` on PATH, as an absolute path
    (FileNotFoundError naming where it looked if none is an executable)."""
    env = os.environ.get("RINGAUG_BIN")
    cand = os.fspath(binary) if binary is not None else env or "ringaug"
    found = shutil.which(cand)
    if found is None:
        whence = "binary=" if binary is not None else "$RINGAUG_BIN" if env else "PATH"
        raise FileNotFoundError(
            f"no ringaug binary: {cand!r} (from {whence}) is not an executable on {os.uname().nodename}; "
            "pass binary=, set $RINGAUG_BIN or put ringaug on PATH")
    return os.path.abspath(found)


def _ensure_ray(address: Optional[str], init_kwargs: Optional[Mapping[str, Any]]) -> None:
    if not ray.is_initialized():
        ray.init(address=address, **dict(init_kwargs or {}))


def _abs(p: PathLike) -> str:
    return os.path.abspath(os.fspath(p))


def _run(item: str, args: List[str], binary: Optional[str], timeout_s: Optional[float]) -> Dict[str, Any]:
    """Run `binary args...` (binary resolved here, on the worker); never raises: the driver
    collects the failures."""
    t0 = time.monotonic()
    code: Optional[int] = None
    out = ""
    try:
        cmd = [find_binary(binary), *args]
    except FileNotFoundError as e:
        cmd, err = [str(binary or "ringaug"), *args], str(e)
    else:
        try:
            r = subprocess.run(cmd, capture_output=True, text=True, errors="replace", timeout=timeout_s)
            code, out, err = r.returncode, r.stdout, r.stderr
        except subprocess.TimeoutExpired as e:
            tail = e.stderr.decode(errors="replace") if isinstance(e.stderr, bytes) else (e.stderr or "")
            err = f"timed out after {timeout_s} s\n{tail}"
        except OSError as e:
            err = f"could not run {cmd[0]!r}: {e}"
    return {
        "item": item,
        "returncode": -1 if code is None else code,
        "ok": code == 0,
        "seconds": time.monotonic() - t0,
        "stdout": out,
        "stderr": err,
        "cmd": json.dumps(cmd),
        "host": os.uname().nodename,
        "pid": os.getpid(),
    }


class _CliWorker:
    """One actor: runs `binary [--config C] <prefix> <per-item args> <suffix>` per item."""

    def __init__(self, binary: Optional[str], config: Optional[str], prefix: List[str], suffix: List[str],
                 item_flag: str, timeout_s: Optional[float]) -> None:
        self.binary = binary
        self.head = (["--config", config] if config else []) + prefix
        self.suffix, self.item_flag, self.timeout_s = suffix, item_flag, timeout_s

    def __call__(self, batch: Dict[str, np.ndarray]) -> Dict[str, np.ndarray]:
        rows = []
        for item in batch["item"]:
            item = str(item)
            rows.append(_run(item, [*self.head, self.item_flag, item, *self.suffix], self.binary, self.timeout_s))
        return {k: np.array([r[k] for r in rows]) for k in rows[0]}


def _map_cli(items: Sequence[str], worker_args: Tuple[Any, ...], num_actors: int, num_cpus: float) -> List[Dict[str, Any]]:
    # One block per item, so that the pool's actors share them out.
    ds = ray.data.from_items([{"item": i} for i in items], override_num_blocks=len(items)).map_batches(
        _CliWorker,
        fn_constructor_args=worker_args,
        batch_size=1,
        batch_format="numpy",
        compute=ray.data.ActorPoolStrategy(size=max(1, min(num_actors, len(items))), max_tasks_in_flight_per_actor=1),
        num_cpus=num_cpus,
    )
    rows = ds.take_all()
    order = {item: k for k, item in enumerate(items)}
    for r in rows:
        r["cmd"] = json.loads(r["cmd"])
        for k in ("returncode", "pid"):
            r[k] = int(r[k])
        r["ok"], r["seconds"] = bool(r["ok"]), float(r["seconds"])
        for k in ("item", "stdout", "stderr", "host"):
            r[k] = str(r[k])
    return sorted(rows, key=lambda r: order[r["item"]])


@ray.remote
def _run_remote(item: str, args: List[str], binary: Optional[str], timeout_s: Optional[float],
                read_after: Optional[str]) -> Dict[str, Any]:
    r = _run(item, args, binary, timeout_s)
    r["cmd"] = json.loads(r["cmd"])
    if r["ok"] and read_after is not None:
        with open(read_after, encoding="utf-8") as f:
            r["read"] = f.read()
    return r


def _one(item: str, args: List[str], binary: Optional[str], num_cpus: float, timeout_s: Optional[float],
         read_after: Optional[str] = None) -> Dict[str, Any]:
    """One command as a Ray task (on a cluster it runs on a worker node like the rest, so the
    driver needs neither the binary nor the shared folders); `read_after`: a file it returns."""
    ref = _run_remote.options(num_cpus=num_cpus).remote(item, args, binary, timeout_s, read_after)
    return ray.get(ref, timeout=None if timeout_s is None else timeout_s + 60)


def _segments(inputs: Iterable[PathLike]) -> List[str]:
    """Files as given, folders as their `*.tfrecord` files (as `ringaug build --input` does).
    Expanded on the driver: a folder it cannot see (a Ray Client driver off the shared file
    system) stays one item, which one actor then builds segment after segment."""
    out = []
    for p in map(_abs, inputs):
        if os.path.isdir(p):
            out += [os.path.join(p, n) for n in os.listdir(p) if n.endswith(".tfrecord") and n != ".tfrecord"]
        else:
            out.append(p)
    return sorted(set(out))


def _binary_arg(binary: Optional[PathLike]) -> Optional[str]:
    """What the workers resolve: `binary` or the driver's `$RINGAUG_BIN` (a path made absolute
    here, a bare name looked up on the worker's PATH), or None: the worker's own `$RINGAUG_BIN`
    or `ringaug` on its PATH."""
    b = os.fspath(binary) if binary is not None else os.environ.get("RINGAUG_BIN")
    return None if not b else _abs(b) if os.sep in b else b


def build(
    inputs: Union[PathLike, Iterable[PathLike]],
    db: PathLike,
    *,
    num_actors: int = 2,
    num_cpus: float = 0.5,
    config: Optional[PathLike] = None,
    binary: Optional[PathLike] = None,
    sparse: bool = False,
    timeout_s: Optional[float] = None,
    address: Optional[str] = None,
    init_kwargs: Optional[Mapping[str, Any]] = None,
) -> Dict[str, Any]:
    """`ringaug [--config C] build --input SEGMENT --out DB --jobs 1 [--sparse]`, one item per
    segment file (folders are expanded to their `*.tfrecord` files), on `num_actors` actors of
    `num_cpus` each. Returns `{"db", "segments": [{"input", "ok", "seconds", "skipped", "host", "pid"}],
    "seconds", "info"}` (`info`: `ringaug db info DB --json`). Raises `CLIError` after every
    segment was tried if any failed (the others are built). `timeout_s` limits each command."""
    t0 = time.monotonic()
    segs = _segments([inputs] if isinstance(inputs, (str, os.PathLike)) else inputs)
    if not segs:
        raise ValueError(f"no segments in {inputs!r}")
    _ensure_ray(address, init_kwargs)
    db_s, bin_s = _abs(db), _binary_arg(binary)
    cfg = _abs(config) if config is not None else None
    suffix = ["--out", db_s, "--jobs", "1"] + (["--sparse"] if sparse else [])
    rows = _map_cli(segs, (bin_s, cfg, ["build"], suffix, "--input", timeout_s), num_actors, num_cpus)
    failed = [r for r in rows if not r["ok"]]
    if failed:
        raise CLIError("ringaug build", failed)
    info = _one("db info", ["db", "info", db_s, "--json"], bin_s, num_cpus, timeout_s)
    if not info["ok"]:
        raise CLIError("ringaug db info", [info])
    return {
        "db": db_s,
        "segments": [
            {"input": r["item"], "ok": r["ok"], "seconds": r["seconds"], "host": r["host"], "pid": r["pid"],
             "skipped": r["stderr"].startswith("skip ")}
            for r in rows
        ],
        "seconds": time.monotonic() - t0,
        "info": json.loads(info["stdout"]),
    }


def epochs(
    db: PathLike,
    out: PathLike,
    epochs: int,
    *,
    seed: int = 0,
    shards: Optional[int] = None,
    num_actors: int = 2,
    num_cpus: float = 0.5,
    size: Optional[str] = None,
    stage: Optional[str] = None,
    extras: Sequence[str] = (),
    config: Optional[PathLike] = None,
    binary: Optional[PathLike] = None,
    timeout_s: Optional[float] = None,
    address: Optional[str] = None,
    init_kwargs: Optional[Mapping[str, Any]] = None,
) -> Dict[str, Any]:
    """`ringaug [--config C] epochs --db DB --out OUT --epochs E --seed S --shard I/N --jobs 1
    [--size HxW] [--stage ST] EXTRAS...`, one item per shard (`shards`, default 2 · num_actors,
    so a slow shard does not hold the pool up), then `ringaug epochs --merge --out OUT`. `extras`:
    further flags, e.g. `("--depth", "--observed", "--ids")`, or `("--clip-len", "4")` for clips. Resumes like the CLI (rerun after a
    failure: finished samples are kept). Returns `{"out", "shards": [{"shard", "ok", "seconds",
    "host", "pid"}], "seconds", "manifest"}` (the merged `manifest.json`)."""
    t0 = time.monotonic()
    n = int(shards) if shards is not None else 2 * num_actors
    if n < 1:
        raise ValueError(f"shards must be at least 1, not {n}")
    _ensure_ray(address, init_kwargs)
    db_s, out_s, bin_s = _abs(db), _abs(out), _binary_arg(binary)
    cfg = _abs(config) if config is not None else None
    suffix = ["--jobs", "1"] + (["--size", size] if size else []) + (["--stage", stage] if stage else []) + list(extras)
    prefix = ["epochs", "--db", db_s, "--out", out_s, "--epochs", str(int(epochs)), "--seed", str(int(seed))]
    items = [f"{i}/{n}" for i in range(n)]
    rows = _map_cli(items, (bin_s, cfg, prefix, suffix, "--shard", timeout_s), num_actors, num_cpus)
    failed = [r for r in rows if not r["ok"]]
    if failed:
        raise CLIError("ringaug epochs", failed)
    # Every shard finished; the last one may already have assembled the infos, but two shards
    # finishing together can each write a manifest that lacks the other's status: assemble once
    # more, alone.
    merged = _one("merge", ["epochs", "--merge", "--out", out_s], bin_s, num_cpus, timeout_s,
                  read_after=os.path.join(out_s, "manifest.json"))
    if not merged["ok"]:
        raise CLIError("ringaug epochs --merge", [merged])
    manifest = json.loads(merged["read"])
    return {
        "out": out_s,
        "shards": [{"shard": r["item"], "ok": r["ok"], "seconds": r["seconds"], "host": r["host"], "pid": r["pid"]}
                   for r in rows],
        "seconds": time.monotonic() - t0,
        "manifest": manifest,
    }


class _Sampler:
    """One actor: an `Augmenter` opened in the actor (by path), one thread."""

    def __init__(self, db: str, config: Optional[str], size: Optional[str], seed: int, opts: Dict[str, bool]) -> None:
        from . import Augmenter  # the native module, imported in the actor

        self.aug = Augmenter(db, config=config, num_threads=1, size=size)
        self.seed, self.opts = seed, opts

    def __call__(self, batch: Dict[str, np.ndarray]) -> Dict[str, Any]:
        cols: Dict[str, List[Any]] = {}
        for e, i in zip(batch["epoch"], batch["index"]):
            s = self.aug.sample(int(i), int(e), self.seed, num_threads=1, **self.opts)
            s["epoch"], s["index"] = int(e), int(i)
            s["objects"] = json.dumps(s["objects"])
            s["rig"] = np.asarray(s["rig"], dtype=np.float64)
            for k, v in s.items():
                cols.setdefault(k, []).append(v)
        out: Dict[str, Any] = {}
        for k, vals in cols.items():
            if k in ("gt_bboxes_3d", "gt_labels_3d"):  # ragged: one array per row
                arr = np.empty(len(vals), dtype=object)
                for j, v in enumerate(vals):
                    arr[j] = v
                out[k] = arr
            else:
                out[k] = np.stack(vals) if isinstance(vals[0], np.ndarray) else np.array(vals)
        return out


def samples(
    db: PathLike,
    keys: Optional[Iterable[Union[int, Tuple[int, int]]]] = None,
    *,
    epochs: int = 1,
    seed: int = 0,
    size: Optional[str] = None,
    config: Optional[PathLike] = None,
    bgr: bool = False,
    depth: bool = False,
    observed: bool = False,
    num_actors: int = 2,
    num_cpus: float = 0.5,
    batch_size: int = 4,
    address: Optional[str] = None,
    init_kwargs: Optional[Mapping[str, Any]] = None,
) -> "ray.data.Dataset":
    """On-line samples: a lazy Ray Dataset of `Augmenter.sample(index, epoch, seed)` for each key
    (`index` for epoch 0, or `(epoch, index)`; default: every index of epochs 0 … epochs − 1),
    computed by `num_actors` actors of one thread each. Row columns: `img` (V, H, W, 3) uint8 (V
    views, the `Augmenter`'s `cameras`), `cam2img`, `lidar2cam`, `lidar2img` (V, 4, 4),
    `gt_bboxes_3d` (N, 7), `gt_labels_3d` (N,),
    `depth`/`observed` on request, `context_name`, `timestamp`, `frame`, `empty`, `rig` (6,),
    `objects` (JSON text), `epoch`, `index`. Rows come in no fixed order (each is a pure function
    of its key); consume with `iter_batches`, `iter_torch_batches`, `write_parquet`, ..."""
    _ensure_ray(address, init_kwargs)
    db_s = _abs(db)
    if keys is None:
        from . import Augmenter

        n = len(Augmenter(db_s, config=None if config is None else _abs(config), num_threads=1))
        pairs = [(e, i) for e in range(epochs) for i in range(n)]
    else:
        pairs = [(0, int(k)) if isinstance(k, (int, np.integer)) else (int(k[0]), int(k[1])) for k in keys]
    if not pairs:
        raise ValueError("no keys")
    items = [{"epoch": e, "index": i} for e, i in pairs]
    ds = ray.data.from_items(items, override_num_blocks=max(1, min(len(items), 4 * num_actors)))
    opts = {"bgr": bgr, "depth": depth, "observed": observed}
    return ds.map_batches(
        _Sampler,
        fn_constructor_args=(db_s, None if config is None else _abs(config), size, int(seed), opts),
        batch_size=batch_size,
        batch_format="numpy",
        compute=ray.data.ActorPoolStrategy(size=max(1, num_actors)),
        num_cpus=num_cpus,
    )
