"""ringaug.ray (Ray Data actor pools running the CLI) against the plain CLI: the same database
and the same epochs, byte for byte; failures come back with the CLI's stderr; on-line samples
equal `Augmenter.sample`.

Needs Ray Data (skipped without it). Run by tools/ray-tests, which sets up target/venv-ray:
    RINGAUG_BIN=target/release/ringaug python -m pytest crates/python/tests/test_ray.py

On 2 cores: a local Ray with 2 CPUs, actors of 0.5 CPU (two actors of 1 CPU each would starve
Ray Data's own tasks: a deadlock), a 256 MiB object store, and every Ray call under a timeout
(pytest-timeout for each test and its fixtures, `timeout_s` for each CLI command).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Dict

import numpy as np
import pytest

# Before Ray starts: no token file in ~/.ray, no usage reporting, every listener on 127.0.0.1.
os.environ.setdefault("RAY_AUTH_MODE", "disabled")
os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")

ray = pytest.importorskip("ray", reason="Ray is not installed (tools/ray-tests sets up a venv with ray[data])")
pytest.importorskip("ray.data", reason="Ray Data is not installed (pip install 'ray[data]')")

import ringaug  # noqa: E402
import ringaug.ray as rr  # noqa: E402

BIN = os.environ.get("RINGAUG_BIN", str(Path(__file__).resolve().parents[3] / "target/release/ringaug"))
SIZE = "160x320"
CMD_TIMEOUT = 180  # seconds, each CLI command
pytestmark = [
    pytest.mark.timeout(420, method="thread"),
    # Ray Data's own settings warn about themselves on first use.
    pytest.mark.filterwarnings("ignore::DeprecationWarning:ray.data.context"),
]


def run(*args: str) -> subprocess.CompletedProcess:
    r = subprocess.run([BIN, *args], capture_output=True, text=True, timeout=CMD_TIMEOUT)
    assert r.returncode == 0, r.stderr
    return r


def tree(root: Path) -> Dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def same_tree(a: Dict[str, bytes], b: Dict[str, bytes], what: str) -> None:
    assert sorted(a) == sorted(b), f"{what}: different files: {sorted(set(a) ^ set(b))}"
    differ = [k for k in a if a[k] != b[k]]
    assert not differ, f"{what}: {differ} differ"


@pytest.fixture(scope="module")
def ray_session():
    # A short temp dir: Ray's socket paths must stay under 107 bytes.
    tmp = tempfile.mkdtemp(prefix="ray", dir="/tmp")
    ray.init(num_cpus=2, include_dashboard=False, object_store_memory=256 * 1024 * 1024, _temp_dir=tmp,
             log_to_driver=True)
    yield
    ray.shutdown()
    shutil.rmtree(tmp, ignore_errors=True)


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    """Two 2-frame synthetic segments and the 320-px settings file."""
    d = tmp_path_factory.mktemp("ringaug_ray")
    (d / "small.toml").write_text("[build]\nworking_width_px = 320\n")
    for seed in (1, 2):
        run("synth", "--out", str(d / f"seg{seed}"), "--frames", "2", "--scale", "0.3", "--seed", str(seed),
            "--no-truth")
    return d


def segments(d: Path) -> list:
    return sorted(str(p) for p in d.glob("seg*/*.tfrecord"))


@pytest.fixture(scope="module")
def dbs(data: Path, ray_session):
    """The database built by one `ringaug build`, and by ringaug.ray.build (one actor per segment)."""
    cli = data / "db_cli"
    run("--config", str(data / "small.toml"), "build", "--input", *segments(data), "--out", str(cli))
    viaray = data / "db_ray"
    summary = rr.build(segments(data), viaray, config=data / "small.toml", num_actors=2, num_cpus=0.5,
                       binary=BIN, timeout_s=CMD_TIMEOUT)
    return cli, viaray, summary


def test_import_ringaug_does_not_import_ray() -> None:
    code = "import sys, ringaug; assert 'ray' not in sys.modules, 'ray imported'; print('ok')"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr


def test_build_over_segments_is_the_cli_database(dbs) -> None:
    cli, viaray, summary = dbs
    # Every file, db.json and the (empty) lock file included.
    same_tree(tree(cli), tree(viaray), "ringaug.ray.build vs ringaug build")
    assert [s["input"] for s in summary["segments"]] == segments(cli.parent)
    assert all(s["ok"] and not s["skipped"] for s in summary["segments"])
    info = json.loads(run("db", "info", str(cli), "--json").stdout)
    assert summary["info"] == info and info["segments"] == 2 and info["frames"] == 4
    # A second run finds both segments built and changes nothing.
    again = rr.build(segments(cli.parent), viaray, config=cli.parent / "small.toml", binary=BIN,
                     timeout_s=CMD_TIMEOUT)
    assert all(s["skipped"] for s in again["segments"])
    same_tree(tree(cli), tree(viaray), "after a rerun")


def test_epochs_over_shards_is_the_single_run(dbs, tmp_path: Path) -> None:
    cli_db, viaray_db, _ = dbs
    config = str(cli_db.parent / "small.toml")
    single = tmp_path / "single"
    run("--config", config, "epochs", "--db", str(viaray_db), "--out", str(single), "--epochs", "2",
        "--seed", "3", "--size", SIZE, "--ids")
    sharded = tmp_path / "sharded"
    summary = rr.epochs(viaray_db, sharded, 2, seed=3, size=SIZE, extras=("--ids",), config=config,
                        num_actors=2, num_cpus=0.5, binary=BIN, timeout_s=CMD_TIMEOUT)
    a, b = tree(single), tree(sharded)

    def content(t: Dict[str, bytes]) -> Dict[str, bytes]:
        return {k: v for k, v in t.items() if not k.startswith("shards/") and k != "manifest.json"}

    same_tree(content(a), content(b), "ringaug.ray.epochs vs ringaug epochs")
    ma, mb = json.loads(a["manifest.json"]), json.loads(b["manifest.json"])
    assert ma["shards"] == {"0/1": {"samples": 8, "finished": 8}}
    assert mb["shards"] == {f"{i}/4": {"samples": 2, "finished": 2} for i in range(4)}
    assert {k: v for k, v in ma.items() if k != "shards"} == {k: v for k, v in mb.items() if k != "shards"}
    assert summary["manifest"] == mb
    assert [s["shard"] for s in summary["shards"]] == ["0/4", "1/4", "2/4", "3/4"]
    assert len({s["pid"] for s in summary["shards"]}) <= 2, summary["shards"]  # the pool's 2 actors
    # Rerun: every sample is found finished, nothing changes.
    rr.epochs(viaray_db, sharded, 2, seed=3, size=SIZE, extras=("--ids",), config=config, binary=BIN,
              timeout_s=CMD_TIMEOUT)
    same_tree(b, tree(sharded), "after a rerun")


def test_failures_raise_with_the_cli_stderr(dbs, data: Path, tmp_path: Path) -> None:
    cli_db, viaray_db, _ = dbs
    bad = tmp_path / "bad.tfrecord"
    bad.write_bytes(b"not a tfrecord at all")
    db = tmp_path / "db"
    good = segments(data)[0]
    with pytest.raises(rr.CLIError) as e:
        rr.build([good, bad], db, config=data / "small.toml", binary=BIN, timeout_s=CMD_TIMEOUT)
    assert [f["item"] for f in e.value.failures] == [str(bad)]
    assert e.value.failures[0]["returncode"] == 1
    assert "bad.tfrecord" in str(e.value) and "error" in e.value.failures[0]["stderr"]
    # The good segment was built all the same.
    assert json.loads(run("db", "info", str(db), "--json").stdout)["segments"] == 1
    # A bad request: every shard fails, each with the CLI's message.
    with pytest.raises(rr.CLIError) as e:
        rr.epochs(viaray_db, tmp_path / "ep", 1, size="100x100", shards=2, binary=BIN, timeout_s=CMD_TIMEOUT)
    assert len(e.value.failures) == 2 and "100x100" in str(e.value)
    assert all(f["returncode"] == 2 for f in e.value.failures)
    # No binary: named in the error.
    with pytest.raises(rr.CLIError, match="no ringaug binary"):
        rr.build([good], db, binary=tmp_path / "nope", timeout_s=CMD_TIMEOUT)


def digest(s: dict) -> str:
    h = hashlib.sha256()
    for k in ("img", "cam2img", "lidar2cam", "lidar2img", "gt_bboxes_3d", "gt_labels_3d"):
        h.update(np.ascontiguousarray(s[k]).tobytes())
    return h.hexdigest()


def test_samples_dataset_is_augmenter_sample(dbs) -> None:
    _, viaray_db, _ = dbs
    keys: list = [0, (1, 2), (0, 3), (2, 1), (1, 0)]
    rows = rr.samples(viaray_db, keys, seed=4, size=SIZE, num_actors=2, batch_size=2).take_all()
    aug = ringaug.Augmenter(viaray_db, size=SIZE, num_threads=1)
    got = sorted((int(r["epoch"]), int(r["index"])) for r in rows)
    assert got == sorted([(0, 0), (1, 2), (0, 3), (2, 1), (1, 0)])
    for r in rows:
        e, i = int(r["epoch"]), int(r["index"])
        want = aug.sample(i, e, 4)
        assert r["img"].shape == (5, 160, 320, 3) and r["img"].dtype == np.uint8
        assert np.asarray(r["gt_bboxes_3d"]).shape == (len(want["gt_labels_3d"]), 7)
        assert digest({k: np.asarray(r[k]) for k in want if k in r}) == digest(want), (e, i)
        assert (r["context_name"], int(r["timestamp"])) == (want["context_name"], want["timestamp"])
        assert json.loads(r["objects"]) == want["objects"]
