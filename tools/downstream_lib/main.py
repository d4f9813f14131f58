"""tools/downstream: does ringaug make a detector better? (see tools/downstream for usage)

run:     synth worlds → ringaug build (full and --sparse) → ringaug export / ringaug epochs →
         training (the conditions × label regimes × seeds of a preset, equal steps) → predictions
         of every checkpoint on the validation export → ringaug export-preds → ringaug eval;
         results.json, results.md, PNG plots.
predict: a checkpoint on any `ringaug export` folder → nuScenes results JSON for `ringaug eval`.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from . import presets as P
from .data import Stream, epochs_sets, export_set
from .train import (evaluate, load_checkpoint, mean_box_predictions, oracle_predictions, predict_set,
                    run, train, write_json)


def log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


class Chain:
    """The ringaug side of a run: worlds, databases and data folders under DIR/data."""

    def __init__(self, bin_: str, out: Path, preset: dict[str, Any]) -> None:
        self.bin, self.root, self.p = bin_, out / "data", preset
        self.root.mkdir(parents=True, exist_ok=True)
        h, w = (int(v) for v in preset["size"].split("x"))
        self.hw = (h, w)
        self.common = P.COMMON_TOML.format(width=w, min_points=max(1, round(200 * (w / 800) ** 2)),
                                           sparse_full_percent=preset["sparse_full_percent"],
                                           size=preset["size"])
        self.seconds: dict[str, float] = {}

    def config(self, name: str, extra: str = "") -> Path:
        path = self.root / f"{name}.toml"
        path.write_text(self.common + extra)
        return path

    def timed(self, what: str, cmd: list[str], done: Path) -> None:
        """Run a ringaug command unless `done` exists (a finished step is not redone)."""
        if done.exists():
            return
        t = time.perf_counter()
        log(f"  {what}: {' '.join(cmd[1:])}")
        run(cmd)
        self.seconds[what] = time.perf_counter() - t

    def worlds(self) -> None:
        s = self.p["synth"]
        for split in ("train", "val"):
            for seed in s[f"{split}_seeds"]:
                d = self.root / "synth" / split / str(seed)
                self.timed(f"synth {split} {seed}", [self.bin, "synth", "--out", str(d), "--frames",
                           str(s[f"{split}_frames"]), "--seed", str(seed), "--scale", str(s["scale"]),
                           "--no-truth"], d / ".done")
                (d / ".done").touch()

    def inputs(self, split: str) -> list[str]:
        return [str(p) for p in sorted((self.root / "synth" / split).glob("*/*.tfrecord"))]

    def databases(self) -> None:
        cfg = str(self.config("common"))
        for name, split, extra in (("train_full", "train", []), ("train_sparse", "train", ["--sparse"]),
                                   ("val", "val", [])):
            db = self.root / "db" / name
            self.timed(f"build {name}", [self.bin, "build", "--config", cfg, "--out", str(db), *extra,
                                         "--input", *self.inputs(split)], db / ".done")
            (db / ".done").touch()

    def export(self, db: str, out: str, split: str) -> Path:
        d = self.root / out
        self.timed(f"export {out}", [self.bin, "export", "--config", str(self.config("common")), "--db",
                                     str(self.root / "db" / db), "--out", str(d), "--split", split],
                   d / "infos" / f"{split}.json")
        return d

    def epochs(self, condition: str, db: str, stage: str, seed: int) -> Path:
        d = self.root / "epochs" / f"{condition}_{db}_{stage}_seed{seed}"
        n = self.p["cache_epochs"][stage]
        cfg = self.config(f"cond_{condition}", P.RINGAUG_CONDITIONS[condition])
        self.timed(f"epochs {d.name}", [self.bin, "epochs", "--config", str(cfg), "--db",
                                        str(self.root / "db" / db), "--out", str(d), "--epochs", str(n),
                                        "--seed", str(seed), "--stage", stage],
                   d / "infos" / "all_epochs.json")
        return d


def streams_for(chain: Chain, condition: str, regime: str, seed: int, steps: int,
                share: float) -> list[tuple[int, Stream]]:
    """What a run trains on, step by step. The ringaug conditions draw their augmentation from a
    seed of their own per training seed (data_seed + seed): three seeds, three draws."""
    dseed = chain.p["data_seed"] + seed
    if condition in ("B", "blank"):
        db = "train_full" if regime == "full" else "train_sparse"
        train_set = export_set(chain.export(db, f"B_{db}", "train"), "train", filter_empty_gt=True)
        return [(0, Stream([train_set], seed, True))]
    if regime == "full":
        return [(0, Stream(epochs_sets(chain.epochs(condition, "train_full", "full", dseed)), seed, False))]
    if condition == "P":
        return [(0, Stream(epochs_sets(chain.epochs(condition, "train_sparse", "full", dseed)), seed, False))]
    pre = chain.epochs(condition, "train_sparse", "pretrain", dseed)
    fine = chain.epochs(condition, "train_sparse", "finetune", dseed)
    switch = int(round(steps * share))
    return [(0, Stream(epochs_sets(pre), seed, False)), (switch, Stream(epochs_sets(fine), seed, False))]


def summary(values: list[float]) -> dict[str, float]:
    a = np.asarray(values, float)
    return {"mean": float(a.mean()), "std": float(a.std(ddof=1)) if len(a) > 1 else 0.0}


def gain(a: list[float], b: list[float]) -> dict[str, Any]:
    """a − b with a Welch 95% interval (t quantile at Welch–Satterthwaite's degrees of freedom)."""
    from scipy import stats

    x, y = np.asarray(a, float), np.asarray(b, float)
    d = float(x.mean() - y.mean())
    if len(x) < 2 or len(y) < 2:
        return {"diff": d, "ci95": None, "significant": False}
    vx, vy = x.var(ddof=1) / len(x), y.var(ddof=1) / len(y)
    se = math.sqrt(vx + vy)
    if se == 0:
        return {"diff": d, "ci95": [d, d], "significant": d != 0}
    df = (vx + vy) ** 2 / (vx ** 2 / (len(x) - 1) + vy ** 2 / (len(y) - 1))
    h = float(stats.t.ppf(0.975, df)) * se
    return {"diff": d, "ci95": [d - h, d + h], "significant": bool(d - h > 0 or d + h < 0)}


def terms(rep: dict[str, Any]) -> dict[str, Any]:
    return {"nds_star": rep["nds_star"], "map": rep["map"], "mate": rep["mate"], "mase": rep["mase"],
            "maoe": rep["maoe"],
            "per_class": {c: {k: v[k] for k in ("ap", "ate", "ase", "aoe", "num_gt", "num_pred")}
                          for c, v in rep["per_class"].items()},
            "bands": {b: {k: v[k] for k in ("nds_star", "map", "mate", "mase", "maoe")}
                      for b, v in rep["distance_bands"].items()}}


def cmd_run(args: argparse.Namespace) -> int:
    preset = P.PRESETS[args.preset]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_all = time.perf_counter()
    chain = Chain(args.bin, out, preset)
    log(f"downstream {args.preset}: worlds and databases under {chain.root}")
    chain.worlds()
    chain.databases()
    val = chain.export("val", "val", "val")
    val_set = export_set(val, "val")
    tc = preset["train"]
    cells: dict[str, dict[str, Any]] = {}
    results: dict[str, Any] = {"preset": args.preset, "seeds": preset["seeds"], "settings": P.describe(args.preset),
                               "cells": cells}
    # The references: the ground truth through the head's own decoding (must be ≈ 1), and the
    # trivial predictor (mean box per class).
    b_full = export_set(chain.export("train_full", "B_train_full", "train"), "train")
    results["oracle"] = terms(evaluate(args.bin, val, oracle_predictions(val_set), out / "oracle_pred.json"))
    results["trivial_mean_box"] = terms(evaluate(args.bin, val, mean_box_predictions([b_full], val_set),
                                                 out / "trivial_pred.json"))
    log(f"  oracle NDS* {results['oracle']['nds_star']:.4f}   trivial (mean box) NDS* "
        f"{results['trivial_mean_box']['nds_star']:.4f}")
    plan = [(c, r) for r in ("full", "sparse") for c in preset["conditions"][r]]
    if preset["blank"]:
        plan.append(("blank", "full"))
    for condition, regime in plan:
        cell = cells.setdefault(condition, {}).setdefault(regime, {"runs": []})
        seeds = preset["seeds"] if condition != "blank" else preset["seeds"][:1]
        for seed in seeds:
            d = out / "runs" / condition / regime / f"seed{seed}"
            done = d / "result.json"
            if done.exists():
                # A finished run (its checkpoint, predictions and metrics) is not trained again:
                # remove its folder to retrain it. One trained with other settings is refused.
                with open(d / "settings.json") as f:
                    old = json.load(f)
                if old["train"] != tc or old["seed"] != seed:
                    raise SystemExit(f"downstream: {d} was trained with other settings than preset "
                                     f"{args.preset}'s; remove it or choose another --out")
                with open(done) as f:
                    cell["runs"].append(json.load(f))
                log(f"  {condition}/{regime}/seed{seed}: finished before ({done})")
                continue
            log(f"  train {condition}/{regime}/seed{seed}")
            streams = streams_for(chain, condition, regime, seed, tc["steps"], tc["pretrain_share"])
            aug = P.PETR_AUG if condition in ("B", "blank") else None
            fig = train(streams, tc, seed, aug, condition == "blank", d, chain.hw, log)
            net, settings = load_checkpoint(d / "model.pt")
            preds = predict_set(net, settings, val_set)
            rep = terms(evaluate(args.bin, val, preds, d / "pred_nuscenes.json"))
            run_rec = {"seed": seed, **rep, "steps": fig["steps"], "seconds": fig["seconds"], "figures": fig}
            write_json(d / "result.json", run_rec)
            cell["runs"].append(run_rec)
            log(f"    NDS* {rep['nds_star']:.4f} mAP {rep['map']:.4f} in {fig['seconds']:.0f} s")
        for k in ("nds_star", "map", "mate", "mase", "maoe"):
            cell[k] = summary([r[k] for r in cell["runs"]])
        cell["mean"], cell["std"] = cell["nds_star"]["mean"], cell["nds_star"]["std"]
    results["gains"] = gains(cells)
    results["loading"] = {"pre_cached": loading_rates(cells),
                          "on_line": online_rate(chain, preset, out)}
    results["data_seconds"] = chain.seconds
    results["seconds"] = time.perf_counter() - t_all
    write_json(out / "results.json", results)
    (out / "results.md").write_text(table(results))
    plots(results, out)
    log(table(results))
    log(f"downstream {args.preset}: {results['seconds']:.0f} s; {out / 'results.json'}")
    return 0


def gains(cells: dict[str, Any]) -> dict[str, Any]:
    g: dict[str, Any] = {}
    for regime in ("full", "sparse"):
        base = cells.get("B", {}).get(regime)
        if not base:
            continue
        for c in ("R", "I", "P"):
            other = cells.get(c, {}).get(regime)
            if other:
                g[f"{c}-B/{regime}"] = {k: gain([r[k] for r in other["runs"]], [r[k] for r in base["runs"]])
                                        for k in ("nds_star", "map", "mate", "mase", "maoe")}
    return g


def loading_rates(cells: dict[str, Any]) -> dict[str, Any]:
    """Pre-cached path: samples/s the loader produced (main process) vs the training step consumed."""
    out = {}
    for c, regimes in cells.items():
        for r, cell in regimes.items():
            f = [x["figures"] for x in cell["runs"]]
            out[f"{c}/{r}"] = {"loaded_per_s": float(np.mean([x["samples_per_s_loaded"] for x in f])),
                               "consumed_per_s": float(np.mean([x["samples_per_s_consumed"] for x in f]))}
    return out


def online_rate(chain: Chain, preset: dict[str, Any], out: Path) -> dict[str, Any]:
    """The on-line path: `ringaug.torch.RingDataset` (condition R's settings) through a DataLoader
    with one worker (the other core trains), timed over a fixed number of samples, beside the
    rate the training step consumes."""
    try:
        import torch
        import ringaug.torch as rt
    except ImportError as e:
        return {"skipped": f"the ringaug package is not installed in this venv ({e})"}
    n = preset.get("online_samples", 16)
    ds = rt.RingDataset(str(chain.root / "db" / "train_full"), seed=chain.p["data_seed"],
                        config=str(chain.config("cond_R", P.RINGAUG_CONDITIONS["R"])), size=chain.p["size"])
    sampler = rt.EpochSampler(ds, shuffle=True, seed=0)
    dl = torch.utils.data.DataLoader(ds, batch_size=1, sampler=sampler, num_workers=1,
                                     collate_fn=rt.collate, multiprocessing_context="fork")
    t = time.perf_counter()
    got = 0
    first = None
    for _ in dl:
        got += 1
        if first is None:
            first = time.perf_counter() - t
        if got >= n:
            break
    total = time.perf_counter() - t
    return {"samples": got, "seconds": total, "first_sample_s": first,
            "produced_per_s": (got - 1) / max(total - (first or 0), 1e-9), "workers": 1}


def table(res: dict[str, Any]) -> str:
    lines = [f"# Downstream benchmark, preset `{res['preset']}`", "",
             "| condition | labels | NDS* (mean ± std) | mAP | mATE | mASE | mAOE | runs |",
             "|---|---|---|---|---|---|---|---|"]
    for c, regimes in res["cells"].items():
        for r, cell in regimes.items():
            lines.append(f"| {c} | {r} | {cell['nds_star']['mean']:.4f} ± {cell['nds_star']['std']:.4f} | "
                         + " | ".join(f"{cell[k]['mean']:.4f}" for k in ("map", "mate", "mase", "maoe"))
                         + f" | {len(cell['runs'])} |")
    lines += ["", f"Trivial predictor (each class's mean box at its mean position): NDS* "
              f"{res['trivial_mean_box']['nds_star']:.4f}; ground truth through the head's decoding: "
              f"{res['oracle']['nds_star']:.4f}.", "", "| gain | NDS* diff | 95% interval | called |",
              "|---|---|---|---|"]
    for k, v in res["gains"].items():
        n = v["nds_star"]
        ci = "n/a" if n["ci95"] is None else f"[{n['ci95'][0]:+.4f}, {n['ci95'][1]:+.4f}]"
        lines.append(f"| {k} | {n['diff']:+.4f} | {ci} | {'yes' if n['significant'] else 'no'} |")
    lines += ["", "Per term (mean over seeds): each gain's terms with their 95% intervals.", "",
              "| gain | mAP | mATE | mASE | mAOE |", "|---|---|---|---|---|"]
    for k, v in res["gains"].items():
        cols = []
        for t in ("map", "mate", "mase", "maoe"):
            g = v[t]
            ci = "" if g["ci95"] is None else f" [{g['ci95'][0]:+.3f}, {g['ci95'][1]:+.3f}]"
            cols.append(f"{g['diff']:+.4f}{ci}")
        lines.append(f"| {k} | " + " | ".join(cols) + " |")
    lines += ["", "Per class and distance band (mean over seeds): AP per class; NDS* per band.", "",
              "| condition | labels | AP vehicle | AP pedestrian | AP cyclist | NDS* 0-30 m | NDS* 30-50 m | NDS* 50+ m |",
              "|---|---|---|---|---|---|---|---|"]
    for c, regimes in res["cells"].items():
        for r, cell in regimes.items():
            runs = cell["runs"]
            ap = [np.mean([x["per_class"][k]["ap"] for x in runs]) for k in ("vehicle", "pedestrian", "cyclist")]
            bands = [np.mean([x["bands"][b]["nds_star"] for x in runs]) for b in ("0-30", "30-50", "50-inf")]
            lines.append(f"| {c} | {r} | " + " | ".join(f"{v:.4f}" for v in ap + bands) + " |")
    return "\n".join(lines) + "\n"


def plots(res: dict[str, Any], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from scipy import stats

    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8))
    for ax, term, label in ((axes[0], "nds_star", "NDS*"), (axes[1], "map", "mAP")):
        names, means, errs, colours = [], [], [], []
        for r, colour in (("full", "tab:blue"), ("sparse", "tab:orange")):
            for c, regimes in res["cells"].items():
                if r in regimes:
                    v = [x[term] for x in regimes[r]["runs"]]
                    names.append(f"{c}\n{r}")
                    means.append(np.mean(v))
                    # 95% interval of the mean (t quantile, n − 1 degrees of freedom)
                    n = len(v)
                    errs.append(float(stats.t.ppf(0.975, n - 1)) * np.std(v, ddof=1) / math.sqrt(n) if n > 1 else 0.0)
                    colours.append(colour)
        ax.bar(range(len(names)), means, yerr=errs, color=colours, capsize=4)
        ax.axhline(res["trivial_mean_box"][term], color="grey", ls="--", lw=1, label="trivial (mean box)")
        ax.set_xticks(range(len(names)), names)
        ax.set_ylabel(f"{label} (validation)")
        ax.set_title(f"{label} per condition and labels (mean, 95% interval over seeds)", fontsize=10)
        ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "nds_star.png", dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    for c, regimes in res["cells"].items():
        for r in regimes:
            curves = []
            for s in regimes[r]["runs"]:
                with open(out / "runs" / c / r / f"seed{s['seed']}" / "loss.json") as f:
                    curves.append([x["loss"] for x in json.load(f)])
            m = np.mean(np.asarray(curves), 0)
            k = max(1, len(m) // 30)
            sm = np.convolve(m, np.ones(k) / k, mode="valid")
            ax.plot(np.arange(len(sm)) + k // 2, sm, label=f"{c}/{r}", ls="-" if r == "full" else "--")
    ax.set_xlabel("optimiser step")
    ax.set_ylabel("training loss (mean over seeds)")
    ax.set_yscale("log")
    ax.legend(fontsize=8, ncol=2)
    ax.set_title("Training loss")
    fig.tight_layout()
    fig.savefig(out / "loss.png", dpi=110)
    plt.close(fig)


def cmd_predict(args: argparse.Namespace) -> int:
    net, settings = load_checkpoint(Path(args.checkpoint))
    export = Path(args.export)
    info = export / "infos" / "val.json"
    if not info.exists():
        raise SystemExit(f"downstream predict: {info} is missing (not a `ringaug export` folder)")
    preds = predict_set(net, settings, export_set(export, "val"))
    out = Path(args.out)
    raw = out.with_name(out.stem + "_mmdet3d.json")
    write_json(raw, preds)
    run([args.bin, "export-preds", "--infos", str(info), "--pred", str(raw), "--out", str(out)])
    log(f"downstream predict: {sum(len(p['pred_instances_3d']['scores_3d']) for p in preds)} boxes over "
        f"{len(preds)} frames → {out}")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    """results.md and the plots again from a finished run's results.json."""
    out = Path(args.dir)
    with open(out / "results.json") as f:
        res = json.load(f)
    (out / "results.md").write_text(table(res))
    plots(res, out)
    print(table(res))
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    """CI's assertions on a finished run: the ground truth survives the head's decoding and
    lifting; every trained model beats the trivial predictor on the validation export; `predict`
    on a saved checkpoint gives the run's own predictions again."""
    out = Path(args.dir)
    with open(out / "results.json") as f:
        res = json.load(f)
    failures = []
    if res["oracle"]["nds_star"] < 0.9:
        failures.append(f"ground truth through the head's decoding scores NDS* {res['oracle']['nds_star']:.4f} < 0.9")
    trivial = res["trivial_mean_box"]["nds_star"]
    n_checked = 0
    for c, regimes in res["cells"].items():
        for r, cell in regimes.items():
            if c == "blank":
                continue
            for run_ in cell["runs"]:
                n_checked += 1
                if not run_["nds_star"] > trivial + 0.02:
                    failures.append(f"{c}/{r}/seed{run_['seed']}: NDS* {run_['nds_star']:.4f} does not beat the "
                                    f"trivial predictor's {trivial:.4f} by 0.02")
    first = next(iter(res["cells"].items()))
    c, regimes = first
    r = next(iter(regimes))
    d = out / "runs" / c / r / f"seed{regimes[r]['runs'][0]['seed']}"
    again = out / "predict_again.json"
    cmd_predict(argparse.Namespace(checkpoint=str(d / "model.pt"), export=str(out / "data" / "val"),
                                   out=str(again), bin=args.bin))
    with open(again) as f1, open(d / "pred_nuscenes.json") as f2:
        if json.load(f1)["results"] != json.load(f2)["results"]:
            failures.append(f"predict on {d / 'model.pt'} does not reproduce the run's predictions")
    n_rerun = 0
    if args.rerun:
        # Determinism: a second run of the same preset from nothing gives the same metrics.
        with open(Path(args.rerun) / "results.json") as f:
            other = json.load(f)
        for c, regimes in res["cells"].items():
            for r, cell in regimes.items():
                for a, b in zip(cell["runs"], other["cells"][c][r]["runs"]):
                    n_rerun += 1
                    keys = ("nds_star", "map", "mate", "mase", "maoe", "per_class", "bands")
                    if any(a[k] != b[k] for k in keys):
                        failures.append(f"{c}/{r}/seed{a['seed']}: a rerun gives other metrics "
                                        f"(NDS* {a['nds_star']!r} vs {b['nds_star']!r})")
    for x in failures:
        log(f"FAIL {x}")
    log(f"downstream check: {n_checked} trained runs against the trivial predictor's NDS* {trivial:.4f}, "
        f"oracle {res['oracle']['nds_star']:.4f}, predict reproduced: {not any('reproduce' in x for x in failures)}")
    print(f"{2 + n_checked + n_rerun - len(failures)} passed, {len(failures)} failed")
    return 1 if failures else 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="tools/downstream", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="the benchmark of a preset")
    r.add_argument("--preset", choices=sorted(P.PRESETS), required=True)
    r.add_argument("--out", required=True)
    r.add_argument("--bin", default=shutil.which("ringaug") or "ringaug")
    p = sub.add_parser("predict", help="a checkpoint's predictions on an export")
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--export", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--bin", default=shutil.which("ringaug") or "ringaug")
    k = sub.add_parser("check", help="CI's assertions on a finished smoke run")
    k.add_argument("dir")
    k.add_argument("--rerun", help="a second run of the same preset: its metrics must be the same")
    k.add_argument("--bin", default=shutil.which("ringaug") or "ringaug")
    q = sub.add_parser("report", help="results.md and the plots again from results.json")
    q.add_argument("dir")
    q.add_argument("--bin", default=shutil.which("ringaug") or "ringaug")
    args = ap.parse_args(argv)
    return {"run": cmd_run, "predict": cmd_predict, "check": cmd_check, "report": cmd_report}[args.cmd](args)
