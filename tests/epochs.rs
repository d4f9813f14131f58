//! `ringaug epochs`, `export`, `export-preds` end to end on a small synthetic database:
//! byte-identical trees for any `--jobs`, resume after SIGKILL, bad input, and the round trip
//! export → perfect predictions → `export-preds` → `ringaug eval` = 1.
#![allow(clippy::unwrap_used, missing_docs)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::Instant;

mod common;
use common::tree;

fn ringaug(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ringaug")).args(args).output().unwrap()
}

fn ok(out: &Output) {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A database of one 3-frame synthetic segment rectified to 320 px (small and quick), and the
/// settings file that builds it.
fn small_db(dir: &Path) -> (PathBuf, PathBuf) {
    let config = dir.join("small.toml");
    std::fs::write(&config, "[build]\nworking_width_px = 320\n").unwrap();
    let seg = dir.join("seg");
    ok(&ringaug(&["synth", "--out", s(&seg), "--frames", "3", "--scale", "0.3", "--no-truth"]));
    let db = dir.join("db");
    ok(&ringaug(&["--config", s(&config), "build", "--input", s(&seg), "--out", s(&db)]));
    (db, config)
}

fn same_tree(a: &BTreeMap<String, Vec<u8>>, b: &BTreeMap<String, Vec<u8>>, what: &str) {
    let (ka, kb): (Vec<_>, Vec<_>) = (a.keys().collect(), b.keys().collect());
    assert_eq!(ka, kb, "{what}: different files");
    for (k, v) in a {
        assert!(b[k] == *v, "{what}: {k} differs");
    }
}

const EPOCHS: &str = "4";
const SIZE: &str = "160x320";

fn epochs_cmd(config: &Path, db: &Path, out: &Path, jobs: &str) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ringaug"));
    c.args(["--config", s(config), "epochs", "--db", s(db), "--out", s(out), "--epochs", EPOCHS]).args([
        "--seed",
        "5",
        "--size",
        SIZE,
        "--jobs",
        jobs,
        "--ids",
        "--observed",
    ]);
    c
}

#[test]
fn epochs_are_the_same_bytes_for_any_jobs_and_after_sigkill() {
    let dir = tempfile::tempdir().unwrap();
    let (db, config) = small_db(dir.path());
    let one = dir.path().join("one");
    ok(&epochs_cmd(&config, &db, &one, "1").output().unwrap());
    let two = dir.path().join("two");
    let t0 = Instant::now();
    ok(&epochs_cmd(&config, &db, &two, "2").output().unwrap());
    let full = t0.elapsed();
    let reference = tree(&one);
    same_tree(&reference, &tree(&two), "--jobs 1 vs --jobs 2");
    // A model cache of 0 MiB holds only the model last read: every other is given up and read
    // again when drawn again, and the run is the same to the byte, settings included.
    let small_cache = dir.path().join("small_cache.toml");
    let base = std::fs::read_to_string(&config).unwrap();
    std::fs::write(&small_cache, format!("{base}\n[recompose]\nmodel_cache_mb = 0\n")).unwrap();
    let cached = dir.path().join("cached");
    ok(&epochs_cmd(&small_cache, &db, &cached, "2").output().unwrap());
    same_tree(&reference, &tree(&cached), "a model cache of one model vs the default");
    // What the tree holds: 4 epochs × 3 samples × 5 views × (JPEG, ids, observed) + parts.
    assert_eq!(reference.keys().filter(|k| k.ends_with(".jpg")).count(), 4 * 3 * 5);
    for k in ["manifest.json", "infos/all_epochs.json", "infos/epoch_000.json", "infos/epoch_003.json"] {
        assert!(reference.contains_key(k), "{k} missing");
    }
    // The same run again writes nothing and changes nothing.
    let again = epochs_cmd(&config, &db, &one, "2").output().unwrap();
    ok(&again);
    assert!(
        String::from_utf8_lossy(&again.stderr).contains("0 written now"),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    same_tree(&reference, &tree(&one), "a finished run run again");

    // Killed at pseudo-random moments over the run's duration, then restarted.
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut interrupted = 0;
    let trials = 20;
    for trial in 0..trials {
        state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        let frac = (state >> 11) as f64 / (1u64 << 53) as f64;
        let out = dir.path().join(format!("kill{trial}"));
        let mut child =
            epochs_cmd(&config, &db, &out, "2").stderr(std::process::Stdio::null()).spawn().unwrap();
        std::thread::sleep(full.mul_f64(frac * 0.9));
        let finished_before_kill = child.try_wait().unwrap().is_some();
        child.kill().ok();
        child.wait().unwrap();
        if !finished_before_kill && !out.join("infos/all_epochs.json").exists() {
            interrupted += 1;
        }
        ok(&epochs_cmd(&config, &db, &out, "2").output().unwrap());
        same_tree(
            &reference,
            &tree(&out),
            &format!("trial {trial} (killed at {:.0}% of a run)", frac * 90.0),
        );
    }
    eprintln!("{interrupted} of {trials} runs were killed before they finished");
    assert!(interrupted >= trials / 2, "only {interrupted} of {trials} kills interrupted a run");
}

#[test]
fn epochs_refuse_bad_requests_and_other_runs_folders() {
    let dir = tempfile::tempdir().unwrap();
    let (db, config) = small_db(dir.path());
    let out = dir.path().join("ep");
    let run = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_ringaug"))
            .args(["--config", s(&config), "epochs", "--db", s(&db), "--out", s(&out), "--epochs", "1"])
            .args(extra)
            .output()
            .unwrap()
    };
    let err = |o: &Output| String::from_utf8_lossy(&o.stderr).into_owned();
    let o = run(&["--size", "150x320"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(err(&o).contains("150x320") && err(&o).contains("multiples of 32"), "{}", err(&o));
    assert!(!out.exists(), "a refused run wrote {}", out.display());
    for (bad, says) in [
        (&["--shard", "2/2"][..], "--shard 2/2"),
        (&["--jobs", "0"][..], "--jobs"),
        (&["--epochs", "0"][..], "epochs"),
    ] {
        let o = run(bad);
        assert_eq!(o.status.code(), Some(2), "{bad:?}");
        assert!(err(&o).contains(says), "{bad:?}: {}", err(&o));
    }
    let o = run(&["--stage", "pretrain", "--size", SIZE]);
    assert_eq!(o.status.code(), Some(2));
    assert!(err(&o).contains("--sparse"), "{}", err(&o));
    // A finished folder, then runs that differ from it: refused, nothing changed.
    ok(&run(&["--size", SIZE, "--seed", "1"]));
    let before = tree(&out);
    let o = run(&["--size", SIZE, "--seed", "2"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(err(&o).contains("seed") && err(&o).contains("manifest.json"), "{}", err(&o));
    let o = run(&["--size", "192x320", "--seed", "1"]);
    assert!(err(&o).contains("views"), "{}", err(&o));
    // The same database rebuilt with other settings.
    std::fs::write(&config, "[build]\nworking_width_px = 288\n").unwrap();
    let db2 = dir.path().join("db2");
    ok(&ringaug(&["--config", s(&config), "build", "--input", s(&dir.path().join("seg")), "--out", s(&db2)]));
    let o = Command::new(env!("CARGO_BIN_EXE_ringaug"))
        .args(["epochs", "--db", s(&db2), "--out", s(&out), "--epochs", "1", "--size", SIZE, "--seed", "1"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(err(&o).contains("database"), "{}", err(&o));
    same_tree(&before, &tree(&out), "after refused runs");
    // --merge of a folder that is not one.
    let o = ringaug(&["epochs", "--merge", "--out", s(&db)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(err(&o).contains("manifest"), "{}", err(&o));
}

#[test]
fn shards_join_into_the_single_run_tree() {
    let dir = tempfile::tempdir().unwrap();
    let (db, config) = small_db(dir.path());
    let single = dir.path().join("single");
    ok(&Command::new(env!("CARGO_BIN_EXE_ringaug"))
        .args([
            "--config",
            s(&config),
            "epochs",
            "--db",
            s(&db),
            "--out",
            s(&single),
            "--epochs",
            "2",
            "--size",
            SIZE,
        ])
        .output()
        .unwrap());
    let sharded = dir.path().join("sharded");
    for shard in ["0/2", "1/2"] {
        let o = Command::new(env!("CARGO_BIN_EXE_ringaug"))
            .args(["--config", s(&config), "epochs", "--db", s(&db), "--out", s(&sharded), "--epochs", "2"])
            .args(["--size", SIZE, "--shard", shard])
            .output()
            .unwrap();
        ok(&o);
        if shard == "0/2" {
            assert!(String::from_utf8_lossy(&o.stderr).contains("--merge"));
            assert!(!sharded.join("infos").exists(), "infos written before every shard finished");
            let m = ringaug(&["epochs", "--merge", "--out", s(&sharded)]);
            assert_eq!(m.status.code(), Some(2));
            assert!(String::from_utf8_lossy(&m.stderr).contains("not written yet"));
        }
    }
    ok(&ringaug(&["epochs", "--merge", "--out", s(&sharded)]));
    let (a, b) = (tree(&single), tree(&sharded));
    // The same samples and info files; only the shard bookkeeping differs.
    let content = |t: &BTreeMap<String, Vec<u8>>| -> BTreeMap<String, Vec<u8>> {
        t.iter()
            .filter(|(k, _)| !k.starts_with("shards/") && *k != "manifest.json")
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect()
    };
    same_tree(&content(&a), &content(&b), "sharded vs single");
    let m: serde_json::Value = serde_json::from_slice(&b["manifest.json"]).unwrap();
    assert_eq!(m["shards"]["0/2"]["finished"], m["shards"]["0/2"]["samples"]);
    assert_eq!(m["shards"]["1/2"]["finished"], 3);
}

/// `ringaug export` of `db` into `val` with `extra` arguments, a perfect detector's predictions of
/// it written as an mmdet3d dump (`dump_path`) and converted (`pred`); NDS* = 1 with and without
/// the export's rig. The instances scored.
fn perfect_predictions_score_one(
    dir: &Path,
    db: &Path,
    config: &Path,
    extra: &[&str],
) -> (PathBuf, PathBuf, PathBuf, usize) {
    let val = dir.join(format!("val{}", extra.join("_")));
    let mut args = vec!["--config", s(config), "export", "--db", s(db), "--out", s(&val), "--size", SIZE];
    args.extend(extra);
    ok(&ringaug(&args));
    let infos: serde_json::Value =
        serde_json::from_slice(&std::fs::read(val.join("infos/val.json")).unwrap()).unwrap();
    let list = infos["data_list"].as_array().unwrap();
    assert_eq!(list.len(), 3);
    // A perfect detector, as an mmdet3d dump in JSON form (by sample_idx = the position).
    let dump: Vec<serde_json::Value> = list
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let inst = s["instances"].as_array().unwrap();
            serde_json::json!({
                "sample_idx": i,
                "pred_instances_3d": {
                    "bboxes_3d": inst.iter().map(|x| x["bbox_3d"].clone()).collect::<Vec<_>>(),
                    "scores_3d": vec![0.9; inst.len()],
                    "labels_3d": inst.iter().map(|x| x["bbox_label_3d"].clone()).collect::<Vec<_>>(),
                }
            })
        })
        .collect();
    let n: usize = list.iter().map(|s| s["instances"].as_array().unwrap().len()).sum();
    let dump_path = dir.join("perfect.json");
    std::fs::write(&dump_path, serde_json::to_vec(&dump).unwrap()).unwrap();
    let pred = dir.join("pred.json");
    ok(&ringaug(&[
        "export-preds",
        "--infos",
        s(&val.join("infos/val.json")),
        "--pred",
        s(&dump_path),
        "--out",
        s(&pred),
    ]));
    let gt = val.join("gt_nuscenes.json");
    for rig in [None, Some(val.join("rig.json"))] {
        let mut args = vec!["eval", "--gt", s(&gt), "--pred", s(&pred), "--json"];
        if let Some(r) = &rig {
            args.extend(["--rig", s(r)]);
        }
        let o = ringaug(&args);
        ok(&o);
        let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        for (k, want) in [("map", 1.0), ("mate", 0.0), ("mase", 0.0), ("maoe", 0.0), ("nds_star", 1.0)] {
            let v = r[k].as_f64().unwrap_or_else(|| panic!("no {k} in {r}"));
            assert!((v - want).abs() < 1e-9, "{k} = {v} (rig {rig:?})");
        }
    }
    (val, dump_path, pred, n)
}

#[test]
fn export_then_perfect_predictions_score_one_and_bad_predictions_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let (db, config) = small_db(dir.path());
    let (val, dump_path, pred, n) = perfect_predictions_score_one(dir.path(), &db, &config, &[]);
    assert!(n > 20, "{n} instances");
    // An unknown class index, a frame the infos lack, a box of 6 numbers: named errors.
    for (bad, says) in [
        (
            serde_json::json!([{"sample_idx": 0, "pred_instances_3d": {"bboxes_3d": [[1,2,0,4,2,1.5,0]], "scores_3d": [0.5], "labels_3d": [3]}}]),
            "label 3",
        ),
        (
            serde_json::json!([{"context_name": "nope", "timestamp": 1, "pred_instances_3d": {"bboxes_3d": [], "scores_3d": [], "labels_3d": []}}]),
            "nope",
        ),
        (
            serde_json::json!([{"sample_idx": 1, "pred_instances_3d": {"bboxes_3d": [[1,2,0,4,2,1.5]], "scores_3d": [0.5], "labels_3d": [0]}}]),
            "6 numbers",
        ),
    ] {
        std::fs::write(&dump_path, serde_json::to_vec(&bad).unwrap()).unwrap();
        let o = ringaug(&[
            "export-preds",
            "--infos",
            s(&val.join("infos/val.json")),
            "--pred",
            s(&dump_path),
            "--out",
            s(&pred),
        ]);
        assert_eq!(o.status.code(), Some(2));
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(says) && e.contains("perfect.json"), "{e}");
    }
}

/// The paper's Waymo-Mono setting: the FRONT camera's export holds one view, its ground truth
/// the objects in FRONT's field of view (fewer than the ring's), its rig one camera, and a perfect
/// detector of it scores NDS* = 1 with that rig; its epochs hold one view per sample.
#[test]
fn a_front_only_export_scores_one_and_its_epochs_hold_one_view() {
    let dir = tempfile::tempdir().unwrap();
    let (db, config) = small_db(dir.path());
    let (val, _, _, n) = perfect_predictions_score_one(dir.path(), &db, &config, &["--cameras", "FRONT"]);
    let (_, _, _, ring) = perfect_predictions_score_one(dir.path(), &db, &config, &[]);
    assert!(n > 0 && n < ring, "FRONT {n} instances, the ring {ring}");
    let rig: serde_json::Value =
        serde_json::from_slice(&std::fs::read(val.join("rig.json")).unwrap()).unwrap();
    assert_eq!(rig["cameras"].as_array().map(Vec::len), Some(1), "{rig}");
    let infos: serde_json::Value =
        serde_json::from_slice(&std::fs::read(val.join("infos/val.json")).unwrap()).unwrap();
    for f in infos["data_list"].as_array().unwrap() {
        assert_eq!(f["images"].as_object().unwrap().keys().collect::<Vec<_>>(), ["CAM_FRONT"]);
    }
    let ep = dir.path().join("mono_epochs");
    let mut c = epochs_cmd(&config, &db, &ep, "2");
    c.args(["--cameras", "FRONT"]);
    ok(&c.output().unwrap());
    let t = tree(&ep);
    assert_eq!(t.keys().filter(|k| k.ends_with(".jpg")).count(), 4 * 3, "one view per sample");
    let all: serde_json::Value = serde_json::from_slice(&t["infos/all_epochs.json"]).unwrap();
    let cams = &all["metainfo"]["ringaug"]["config"]["cameras"];
    assert_eq!(cams, &serde_json::json!(["FRONT"]), "the run's settings record the rig");
    let bad = ringaug(&["export", "--db", s(&db), "--out", s(&dir.path().join("x")), "--cameras", "REAR"]);
    assert_eq!(bad.status.code(), Some(2), "{}", String::from_utf8_lossy(&bad.stderr));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown camera \"REAR\""));
}

#[test]
fn a_full_disk_is_a_clear_error_keeps_what_was_written_and_the_run_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let (db, config) = small_db(dir.path());
    let reference = dir.path().join("reference");
    ok(&epochs_cmd(&config, &db, &reference, "2").output().unwrap());
    let want = tree(&reference);
    // Room for about half of the epochs (tmpfs counts whole 4 KiB pages).
    let room = want.values().map(|v| v.len().div_ceil(4096) * 4096).sum::<usize>() / 2;
    let mnt = dir.path().join("mnt");
    let out = dir.path().join("out");
    std::fs::create_dir_all(&mnt).unwrap();
    std::fs::create_dir_all(&out).unwrap();
    // The reference run's command line, onto the small disk (single-quoted for the shell).
    let on_disk = epochs_cmd(&config, &db, &mnt.join("ep"), "2");
    let quoted: Vec<String> = std::iter::once(on_disk.get_program())
        .chain(on_disk.get_args())
        .map(|a| format!("'{}'", a.to_str().unwrap()))
        .collect();
    let cmd = quoted.join(" ");
    let script = format!(
        "mount -t tmpfs -o size={room} tmpfs \"$MNT\"
         set +e
         {cmd} 2> \"$OUT/full.stderr\"; echo $? > \"$OUT/full.rc\"
         set -e
         cp -r \"$MNT/ep\" \"$OUT/after_full\"
         mount -o remount,size={} \"$MNT\"
         {cmd} 2> \"$OUT/resumed.stderr\"
         cp -r \"$MNT/ep\" \"$OUT/resumed\"",
        room * 4
    );
    let env = [("MNT", mnt), ("OUT", out.clone())];
    let env: Vec<(&str, &Path)> = env.iter().map(|(k, v)| (*k, v.as_path())).collect();
    let Some(run) = common::in_private_mount_namespace(&script, &env) else {
        eprintln!("skipped: this machine allows no private mount namespace (unshare -rm), so no small disk");
        return;
    };
    let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap_or_default();
    assert!(
        run.status.success(),
        "namespace script: {} {}",
        String::from_utf8_lossy(&run.stderr),
        read("resumed.stderr")
    );
    let stderr = read("full.stderr");
    assert_ne!(read("full.rc").trim(), "0", "epochs onto a full disk exited 0: {stderr}");
    assert!(stderr.contains("No space left on device"), "no words for a full disk: {stderr}");
    assert!(stderr.contains("/ep/"), "the error names no file: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    eprintln!(
        "full disk (exit {}): {}",
        read("full.rc").trim(),
        stderr.lines().filter(|l| l.contains("error")).collect::<Vec<_>>().join(" | ")
    );
    // What was written before the disk filled is whole and final; nothing half-written is left.
    let after = tree(&out.join("after_full"));
    assert!(after.len() < want.len(), "the small disk held everything ({} files)", after.len());
    // The manifest and the shard's progress record are rewritten (atomically) as the run goes:
    // whole JSON, perhaps an earlier state.
    for (k, v) in &after {
        let final_bytes = want.get(k).is_some_and(|w| w == v);
        let progress = (k == "manifest.json" || k.starts_with("shards/"))
            && serde_json::from_slice::<serde_json::Value>(v).is_ok();
        assert!(final_bytes || progress || k == "epochs.lock", "{k}: not a finished file of the run");
    }
    // On a disk with room, the same command finishes the run: the uninterrupted tree.
    let mut resumed = tree(&out.join("resumed"));
    let mut want = want;
    resumed.remove("epochs.lock");
    want.remove("epochs.lock");
    same_tree(&want, &resumed, "resumed after a full disk");
}

/// Sparse supervision: a `--sparse` database annotates each track once, in the frame where its
/// box centre is nearest the vehicle origin (the rule recomputed here from the segment's own
/// labels). `ringaug export` of it writes those labels only (each track at most once over the
/// segment, always at its nearest frame), its `sparse_keep` models are those annotations, and a
/// segment kept fully annotated keeps every label.
#[test]
fn a_sparse_database_annotates_each_track_once_at_its_nearest_frame() {
    let dir = tempfile::tempdir().unwrap();
    let seg = dir.path().join("seg");
    ok(&ringaug(&[
        "synth",
        "--out",
        s(&seg),
        "--frames",
        "6",
        "--seed",
        "3",
        "--scale",
        "0.3",
        "--no-truth",
    ]));
    let build = |name: &str, percent: f64| {
        let config = dir.path().join(format!("{name}.toml"));
        std::fs::write(
            &config,
            format!("[build]\nworking_width_px = 320\nsparse_full_percent = {percent}\n"),
        )
        .unwrap();
        let db = dir.path().join(name);
        ok(&ringaug(&["--config", s(&config), "build", "--sparse", "--input", s(&seg), "--out", s(&db)]));
        let out = dir.path().join(format!("{name}_export"));
        ok(&ringaug(&["export", "--db", s(&db), "--out", s(&out), "--split", "train", "--size", "128x320"]));
        (db, out)
    };
    let json =
        |p: &Path| -> serde_json::Value { serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap() };
    let (db, out) = build("sparse", 0.0);
    let (full_db, full_out) = build("kept", 100.0);
    let name = std::fs::read_dir(db.join("scenes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "json"))
        .unwrap();
    let scenes = json(&name);
    // The rule, from the segment's labels: per track the nearest frame (BEV distance of the box
    // centre), among its frames as a movable label with LiDAR points.
    let mut nearest: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    let mut frame_of_token: BTreeMap<String, usize> = BTreeMap::new();
    let segment = scenes["segment"].as_str().unwrap().to_string();
    for f in scenes["frames"].as_array().unwrap() {
        let i = f["index"].as_u64().unwrap() as usize;
        frame_of_token.insert(format!("{segment}_{}", f["timestamp_micros"]), i);
        for l in f["labels"].as_array().unwrap() {
            let class = l["class"].as_str().unwrap();
            let points = l["num_lidar_points_in_box"].as_i64().unwrap_or(1);
            if !["vehicle", "pedestrian", "cyclist"].contains(&class) || points < 1 {
                continue;
            }
            let b = l["box_waymo"].as_array().unwrap();
            let d = b[0].as_f64().unwrap().hypot(b[1].as_f64().unwrap());
            let e = nearest.entry(l["id"].as_str().unwrap().to_string()).or_insert((d, i));
            if d < e.0 {
                *e = (d, i);
            }
        }
    }
    // Every label of the sparse export is a track's nearest frame, each track at most once.
    let label_at = |frame: usize, centre: &[f64]| -> String {
        let f = &scenes["frames"][frame];
        let l = f["labels"]
            .as_array()
            .unwrap()
            .iter()
            .find(|l| {
                let b = l["box_waymo"].as_array().unwrap();
                (0..3).all(|k| (b[k].as_f64().unwrap() - centre[k]).abs() < 1e-4)
            })
            .expect("an exported box is one of the frame's labels");
        l["id"].as_str().unwrap().to_string()
    };
    let count = |out: &Path| -> (usize, BTreeMap<String, Vec<usize>>) {
        let gt = json(&out.join("gt_nuscenes.json"));
        let mut tracks: BTreeMap<String, Vec<usize>> = BTreeMap::new();
        let mut n = 0;
        for (token, boxes) in gt["results"].as_object().unwrap() {
            let frame = frame_of_token[token];
            for b in boxes.as_array().unwrap() {
                let c: Vec<f64> =
                    b["translation"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
                tracks.entry(label_at(frame, &c)).or_default().push(frame);
                n += 1;
            }
        }
        (n, tracks)
    };
    let (n_sparse, tracks) = count(&out);
    let (n_full, full_tracks) = count(&full_out);
    assert!(n_sparse > 0 && n_sparse < n_full, "sparse {n_sparse} labels vs {n_full} when fully annotated");
    for (id, frames) in &tracks {
        assert_eq!(
            frames,
            &vec![nearest[id].1],
            "track {id}: exported at frames {frames:?}, nearest at {}",
            nearest[id].1
        );
    }
    // The fully annotated build keeps tracks over several frames.
    assert!(full_tracks.values().any(|f| f.len() > 1));
    // Its models: sparse_keep exactly where the track is annotated; all kept when fully annotated.
    for (db, all) in [(&db, false), (&full_db, true)] {
        let objects = json(&db.join("objects").join(name.file_name().unwrap()));
        let list = objects["objects"].as_array().unwrap();
        assert!(!list.is_empty());
        for o in list {
            let id = o["track_id"].as_str().unwrap();
            let keep = o["sparse_keep"].as_bool().unwrap();
            let want = all || nearest.get(id).is_some_and(|(_, f)| *f as u64 == o["frame"].as_u64().unwrap());
            assert_eq!(keep, want, "object {id} of frame {}", o["frame"]);
        }
    }
}

#[test]
fn clips_are_the_same_bytes_for_any_jobs_resume_and_refuse_what_they_cannot_cut() {
    let dir = tempfile::tempdir().unwrap();
    let (db, config) = small_db(dir.path());
    let clips =
        |out: &Path, jobs: &str, len: &str| {
            let mut c = Command::new(env!("CARGO_BIN_EXE_ringaug"));
            c.args(["--config", s(&config), "epochs", "--db", s(&db), "--out", s(out), "--epochs", "3"])
                .args(["--seed", "2", "--size", SIZE, "--jobs", jobs, "--clip-len", len]);
            c
        };
    let one = dir.path().join("one");
    ok(&clips(&one, "1", "3").output().unwrap());
    let two = dir.path().join("two");
    let t0 = Instant::now();
    ok(&clips(&two, "2", "3").output().unwrap());
    let full = t0.elapsed();
    let reference = tree(&one);
    same_tree(&reference, &tree(&two), "clips: --jobs 1 vs --jobs 2");
    // 3 epochs × 1 clip × 3 frames × 5 views, one part per clip.
    assert_eq!(reference.keys().filter(|k| k.ends_with(".jpg")).count(), 3 * 3 * 5);
    assert_eq!(reference.keys().filter(|k| k.starts_with("parts/") && k.contains("clip_")).count(), 3);
    let infos: serde_json::Value = serde_json::from_slice(&reference["infos/all_epochs.json"]).unwrap();
    let list = infos["data_list"].as_array().unwrap();
    assert_eq!(list.len(), 9, "every frame of every clip, none left out");
    for (k, f) in list.iter().enumerate() {
        let i = k % 3;
        assert_eq!(f["frame_idx"], i);
        assert_eq!(f["scene_token"], list[k - i]["scene_token"]);
        assert_eq!(f["prev"], if i == 0 { serde_json::json!("") } else { list[k - 1]["token"].clone() });
        assert_eq!(f["next"], if i == 2 { serde_json::json!("") } else { list[k + 1]["token"].clone() });
        assert_eq!(f["ego2global"].as_array().unwrap().len(), 4);
        assert_eq!(f["ringaug"]["frame"], i, "a clip's frames in time order");
        for inst in f["instances"].as_array().unwrap() {
            assert!(
                inst["instance_id"].is_u64() && inst["track_id"].is_string() && inst["velocity"].is_array()
            );
        }
    }
    // Killed in the middle, then restarted: the same tree.
    for (trial, frac) in [0.3, 0.6].into_iter().enumerate() {
        let out = dir.path().join(format!("kill{trial}"));
        let mut child = clips(&out, "2", "3").stderr(std::process::Stdio::null()).spawn().unwrap();
        std::thread::sleep(full.mul_f64(frac));
        child.kill().ok();
        child.wait().unwrap();
        ok(&clips(&out, "2", "3").output().unwrap());
        same_tree(&reference, &tree(&out), &format!("clips killed at {:.0}%", frac * 100.0));
    }
    let err = |o: &Output| String::from_utf8_lossy(&o.stderr).into_owned();
    // Clips longer than the segment: a named error, nothing written.
    let long = dir.path().join("long");
    let o = clips(&long, "1", "4").output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(err(&o).contains("no segment holds a clip of 4 frames"), "{}", err(&o));
    assert!(!long.join("infos").exists());
    // A folder of another clip length, or of single samples, is another run.
    let o = clips(&one, "1", "2").output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(err(&o).contains("manifest.json") && err(&o).contains("clip_len"), "{}", err(&o));
    // Single samples into the clip folder, with settings that give the same sample count (the
    // clip length at its default, as a settings file): refused by the key only the clips write.
    let four = dir.path().join("four.toml");
    std::fs::write(&four, "[build]\nworking_width_px = 320\n[recompose.clip]\nlen = 3\n").unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_ringaug"))
        .args(["--config", s(&four), "epochs", "--db", s(&db), "--out", s(&one), "--epochs", "3"])
        .args(["--seed", "2", "--size", SIZE])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(err(&o).contains("clip_len"), "{}", err(&o));
    same_tree(&reference, &tree(&one), "after refused runs");
    // `ringaug sample --clip`: each frame's pictures and the clip's montage; a clip beyond the
    // database's is named.
    let png = dir.path().join("png");
    let o = ringaug(&["--config", s(&config), "sample", "--db", s(&db), "--clip", "0", "--clip-len", "3"]);
    ok(&o);
    let o = ringaug(&[
        "--config",
        s(&config),
        "sample",
        "--db",
        s(&db),
        "--clip",
        "0",
        "--clip-len",
        "3",
        "--png",
        s(&png),
        "--json",
    ]);
    ok(&o);
    for k in 0..3 {
        assert!(png.join(format!("frame_{k}/montage.png")).exists());
    }
    assert!(png.join("clip.png").exists());
    let doc: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc["frames"].as_array().unwrap().len(), 3);
    let o = ringaug(&["--config", s(&config), "sample", "--db", s(&db), "--clip", "1", "--clip-len", "3"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(err(&o).contains("clip 1 is out of range"), "{}", err(&o));
}
