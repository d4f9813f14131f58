//! End-to-end tests of the `ringaug` binary on the real sample frame.
#![allow(clippy::unwrap_used, missing_docs)]

use std::path::PathBuf;
use std::process::{Command, Output};

mod common;

fn sample() -> PathBuf {
    std::env::var("RINGAUG_SAMPLE").map(PathBuf::from).unwrap_or_else(|_| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/pvps_data_one_frame.tfrecord")
    })
}

fn ringaug(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ringaug")).args(args).output().unwrap()
}

/// `ringaug synth --out OUT --frames N --seed S --scale F --no-truth`, which must succeed.
fn synth_segment(out: &std::path::Path, frames: &str, seed: &str, scale: &str) {
    let o = out.to_str().unwrap();
    let out =
        ringaug(&["synth", "--out", o, "--frames", frames, "--seed", seed, "--scale", scale, "--no-truth"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn inspect_json_reports_the_sample() {
    let s = sample();
    let out = ringaug(&["inspect", "--json", s.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let frames = v["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 1);
    let f = &frames[0];
    assert_eq!(f["segment"], "1024360143612057520_3580_000_3600_000");
    assert_eq!(f["timestamp_micros"], 1_553_735_853_462_203_i64);
    assert_eq!(f["laser_labels"], 75);
    let cams: Vec<(String, u64, u64)> = f["cameras"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["name"].as_str().unwrap().to_string(),
                c["width"].as_u64().unwrap(),
                c["height"].as_u64().unwrap(),
            )
        })
        .collect();
    let expected = [
        ("FRONT", 1920, 1280),
        ("FRONT_LEFT", 1920, 1280),
        ("FRONT_RIGHT", 1920, 1280),
        ("SIDE_LEFT", 1920, 886),
        ("SIDE_RIGHT", 1920, 886),
    ]
    .map(|(n, w, h)| (n.to_string(), w, h));
    assert_eq!(cams, expected);
    let by_class = f["labels_by_class"].as_object().unwrap();
    let total: u64 =
        ["vehicle", "pedestrian", "cyclist", "sign"].iter().map(|k| by_class[*k].as_u64().unwrap()).sum();
    assert_eq!(total, 75);
    assert_eq!(f["lidar_points"], 0);
}

#[test]
fn inspect_png_writes_montage_and_bev() {
    let dir = tempfile::tempdir().unwrap();
    let s = sample();
    let out = ringaug(&["inspect", s.to_str().unwrap(), "--png", dir.path().to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stem = "1024360143612057520_3580_000_3600_000_1553735853462203";
    let montage = image::open(dir.path().join(format!("{stem}_cameras.png"))).unwrap();
    // Five 480-px panels with 4-px gaps; 320-px front panels under a 24-px caption.
    assert_eq!((montage.width(), montage.height()), (5 * 480 + 4 * 4, 320 + 24));
    let bev = image::open(dir.path().join(format!("{stem}_bev.png"))).unwrap();
    assert_eq!(bev.width(), bev.height());
    // No temporary files are left behind.
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 2, "{names:?}");
}

#[test]
fn corrupt_input_is_reported_not_panicked() {
    let dir = tempfile::tempdir().unwrap();
    let mut bytes = std::fs::read(sample()).unwrap();
    bytes[100_000] ^= 0xff;
    let bad = dir.path().join("bad.tfrecord");
    std::fs::write(&bad, &bytes).unwrap();
    let out = ringaug(&["inspect", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.tfrecord") && err.contains("byte offset 0") && err.contains("CRC"), "{err}");
    assert!(!err.contains("panicked"));
}

#[test]
fn bad_config_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("bad.toml");
    std::fs::write(&cfg, "[inspect]\nmontage_scale = 3.0\n").unwrap();
    let s = sample();
    let out = ringaug(&["--config", cfg.to_str().unwrap(), "inspect", s.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("inspect.montage_scale"));
    std::fs::write(&cfg, "[inspect]\nmontage_scal = 0.5\n").unwrap();
    let out = ringaug(&["--config", cfg.to_str().unwrap(), "inspect", s.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("montage_scal"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn synth_then_inspect_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let out = ringaug(&[
        "synth",
        "--out",
        dir.path().to_str().unwrap(),
        "--frames",
        "1",
        "--scale",
        "0.1",
        "--no-truth",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let file = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "tfrecord"))
        .unwrap();
    let out = ringaug(&["inspect", "--json", file.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let f = &v["frames"][0];
    assert_eq!(f["cameras"].as_array().unwrap().len(), 5);
    assert_eq!(f["cameras"][0]["width"], 192);
    assert!(f["lidar_points"].as_u64().unwrap() > 100_000);
    assert!(f["laser_labels"].as_u64().unwrap() > 10);
    assert_eq!(f["labels_by_class"]["sign"], 0);
}

#[test]
fn eval_rig_from_a_tfrecord_drops_unseen_ground_truth() {
    let dir = tempfile::tempdir().unwrap();
    let b = |x: f64, score: Option<f64>| {
        let mut v = serde_json::json!({
            "translation": [x, 0.0, 1.0], "size": [2.0, 4.5, 1.6], "rotation": [1.0, 0.0, 0.0, 0.0],
            "detection_name": "vehicle", "num_pts": 50
        });
        if let Some(s) = score {
            v["detection_score"] = serde_json::json!(s);
        }
        v
    };
    // One car ahead (seen by FRONT), one behind the ego (seen by no camera); only the first is predicted.
    let gt = serde_json::json!({"meta": {}, "results": {"s0": [b(20.0, None), b(-20.0, None)]}});
    let pred = serde_json::json!({"meta": {}, "results": {"s0": [b(20.0, Some(0.9))]}});
    let (g, p) = (dir.path().join("gt.json"), dir.path().join("pred.json"));
    std::fs::write(&g, gt.to_string()).unwrap();
    std::fs::write(&p, pred.to_string()).unwrap();
    let run = |extra: &[&str]| {
        let mut args = vec!["eval", "--gt", g.to_str().unwrap(), "--pred", p.to_str().unwrap(), "--json"];
        args.extend_from_slice(extra);
        let out = ringaug(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        v["per_class"]["vehicle"]["ap"].as_f64().unwrap()
    };
    let s = sample();
    let (all, seen) = (run(&[]), run(&["--rig", s.to_str().unwrap()]));
    assert!(all < 0.6, "without the rig the unseen car is a miss: AP {all}");
    assert!((seen - 1.0).abs() < 1e-12, "with the rig only the seen car counts: AP {seen}");
}

#[test]
fn build_db_info_resume_and_freespace() {
    let dir = tempfile::tempdir().unwrap();
    let seg = dir.path().join("seg");
    let out =
        ringaug(&["synth", "--out", seg.to_str().unwrap(), "--frames", "1", "--scale", "0.2", "--no-truth"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let db = dir.path().join("db");
    let build = || {
        ringaug(&["build", "--input", seg.to_str().unwrap(), "--out", db.to_str().unwrap(), "--jobs", "2"])
    };
    let out = build();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = ringaug(&["db", "info", db.to_str().unwrap(), "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in ["segments", "frames", "objects", "objects_by_class", "bytes", "freespace_maps"] {
        assert!(v.get(key).is_some(), "db info lacks {key}: {v}");
    }
    assert_eq!(
        (v["segments"].as_u64(), v["frames"].as_u64(), v["freespace_maps"].as_u64()),
        (Some(1), Some(1), Some(1))
    );
    // A second run skips the finished segment.
    let out = build();
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("skip"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A bad input is reported, the others still build, and the exit code says so.
    let bad = seg.join("bad.tfrecord");
    std::fs::write(&bad, b"not a tfrecord at all").unwrap();
    let out = build();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("bad.tfrecord"));
    // Freespace views.
    let png = dir.path().join("fs");
    let file = std::fs::read_dir(&seg)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.to_string_lossy().contains("synth_"))
        .unwrap();
    let out = ringaug(&["freespace", file.to_str().unwrap(), "--png", png.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::read_dir(&png).unwrap().count(), 1);
}

#[test]
fn sample_is_the_same_bytes_in_two_processes_and_reports_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let seg = dir.path().join("seg");
    let out =
        ringaug(&["synth", "--out", seg.to_str().unwrap(), "--frames", "2", "--scale", "0.3", "--no-truth"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let db = dir.path().join("db");
    let out = ringaug(&["build", "--input", seg.to_str().unwrap(), "--out", db.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let run = |png: &std::path::Path, threads: &str, index: &str| {
        Command::new(env!("CARGO_BIN_EXE_ringaug"))
            .env("RAYON_NUM_THREADS", threads)
            .args(["sample", "--db", db.to_str().unwrap(), "--index", index, "--epoch", "3", "--seed", "9"])
            .args(["--json", "--png", png.to_str().unwrap()])
            .output()
            .unwrap()
    };
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let (out_a, out_b) = (run(&a, "1", "1"), run(&b, "2", "1"));
    assert!(out_a.status.success(), "{}", String::from_utf8_lossy(&out_a.stderr));
    assert_eq!(out_a.stdout, out_b.stdout, "JSON differs between processes and thread counts");
    let mut names: Vec<String> = std::fs::read_dir(&a)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names.len(), 22, "{names:?}");
    for n in &names {
        assert_eq!(std::fs::read(a.join(n)).unwrap(), std::fs::read(b.join(n)).unwrap(), "{n} differs");
    }
    let v: serde_json::Value = serde_json::from_slice(&out_a.stdout).unwrap();
    for key in ["key", "scene", "rig", "cameras", "objects", "stats"] {
        assert!(v.get(key).is_some(), "sample JSON lacks {key}");
    }
    assert_eq!(v["key"]["epoch"], 3);
    assert_eq!(v["cameras"].as_array().unwrap().len(), 5);
    for key in ["pitch_deg", "roll_deg", "forward_m", "yaw_deg", "lateral_m", "vertical_m"] {
        assert!(v["rig"][key].as_f64().is_some_and(|x| x.abs() <= 2.0), "rig.{key}: {}", v["rig"]);
    }
    // --no-rig: no motion, every pixel observed.
    let out = Command::new(env!("CARGO_BIN_EXE_ringaug"))
        .args(["sample", "--db", db.to_str().unwrap(), "--index", "1", "--epoch", "3", "--seed", "9"])
        .args(["--json", "--no-rig"])
        .output()
        .unwrap();
    let nominal: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(nominal["rig"].as_object().unwrap().values().all(|x| x.as_f64() == Some(0.0)));
    assert!(nominal["cameras"].as_array().unwrap().iter().all(|c| c["observed"].as_f64() == Some(1.0)));
    let objects = v["objects"].as_array().unwrap();
    assert!(!objects.is_empty());
    for o in objects {
        assert_eq!(o["box"].as_array().unwrap().len(), 7);
        assert_eq!(o["inserted"].as_bool().unwrap(), o["source"].is_object());
    }
    // The ids image holds 1 + the object's index, never more.
    let ids = image::open(a.join("FRONT_ids.png")).unwrap().into_luma16();
    assert!(ids.pixels().all(|p| usize::from(p[0]) <= objects.len()));
    // Bad input: an index out of range, a folder that is not a database.
    let out = run(&a, "1", "99");
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("out of range"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = ringaug(&["sample", "--db", seg.to_str().unwrap(), "--index", "0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no db.json"));
}

#[test]
fn concurrent_build_shards_into_one_database_keep_every_segment() {
    let dir = tempfile::tempdir().unwrap();
    let seg = dir.path().join("seg");
    for seed in ["1", "2"] {
        synth_segment(&seg, "1", seed, "0.2");
    }
    let db = dir.path().join("db");
    for _ in 0..3 {
        let _ = std::fs::remove_dir_all(&db);
        let children: Vec<_> = ["0/2", "1/2"]
            .iter()
            .map(|shard| {
                Command::new(env!("CARGO_BIN_EXE_ringaug"))
                    .args(["build", "--input", seg.to_str().unwrap(), "--out", db.to_str().unwrap()])
                    .args(["--shard", shard, "--jobs", "1"])
                    .stderr(std::process::Stdio::piped())
                    .spawn()
                    .unwrap()
            })
            .collect();
        for c in children {
            let out = c.wait_with_output().unwrap();
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        }
        let out = ringaug(&["db", "info", db.to_str().unwrap(), "--json"]);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["segments"].as_u64(), Some(2), "a shard's segment was lost: {v}");
    }
}

#[test]
fn malformed_inputs_give_one_named_error_never_silent_success() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    std::fs::write(p("empty.tfrecord"), b"").unwrap();
    std::fs::write(p("short.tfrecord"), b"hello\n").unwrap();
    std::fs::write(p("text.tfrecord"), "not a record at all\n".repeat(50)).unwrap();
    std::fs::create_dir_all(p("no_segments")).unwrap();
    let s = |n: &str| p(n).to_str().unwrap().to_string();
    let cases: Vec<(Vec<String>, i32, &str)> = vec![
        (vec!["inspect".into(), s("empty.tfrecord")], 1, "no frames"),
        (vec!["freespace".into(), s("empty.tfrecord"), "--png".into(), s("fs")], 1, "no frames"),
        (vec!["inspect".into(), s("short.tfrecord")], 1, "not a TFRecord file"),
        (vec!["inspect".into(), s("text.tfrecord")], 1, "not a TFRecord file"),
        (vec!["inspect".into(), s("missing.tfrecord")], 1, "cannot read it"),
        (
            vec!["build".into(), "--input".into(), s("no_segments"), "--out".into(), s("db")],
            2,
            "no .tfrecord file",
        ),
        (
            vec![
                "build".into(),
                "--input".into(),
                s("text.tfrecord"),
                "--out".into(),
                s("db2"),
                "--jobs".into(),
                "0".into(),
            ],
            2,
            "--jobs must be at least 1",
        ),
        (vec!["db".into(), "info".into(), s("no_segments")], 2, "not a ringaug database"),
        (vec!["synth".into(), "--out".into(), s("syn"), "--scale".into(), "-1".into()], 2, "--scale -1"),
        (
            vec!["epochs".into(), "--db".into(), s("no_segments"), "--out".into(), s("ep")],
            2,
            "not a ringaug database",
        ),
        (vec!["epochs".into(), "--merge".into(), "--out".into(), s("no_segments")], 2, "no manifest"),
        (
            vec!["sample".into(), "--db".into(), s("no_segments"), "--index".into(), "0".into()],
            2,
            "not a ringaug database",
        ),
        (
            vec!["export".into(), "--db".into(), s("no_segments"), "--out".into(), s("val")],
            2,
            "not a ringaug database",
        ),
        (
            vec![
                "export-preds".into(),
                "--infos".into(),
                s("missing.json"),
                "--pred".into(),
                s("p.json"),
                "--out".into(),
                s("o.json"),
            ],
            2,
            "missing.json",
        ),
        (
            vec!["eval".into(), "--gt".into(), s("missing.json"), "--pred".into(), s("p.json")],
            2,
            "missing.json",
        ),
    ];
    for (args, code, says) in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = ringaug(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        // Each cause once (typed errors that print their source are not repeated).
        let first = err.lines().next().unwrap_or_default();
        for part in first.split(": ").filter(|x| x.len() > 12) {
            assert_eq!(first.matches(part).count(), 1, "{args:?}: repeated {part:?} in {first}");
        }
    }
    assert!(!p("db").exists(), "a build of nothing left a database folder");
}

#[test]
fn build_is_the_same_bytes_for_any_jobs_and_after_sigkill() {
    let dir = tempfile::tempdir().unwrap();
    let seg = dir.path().join("seg");
    for seed in ["1", "2"] {
        synth_segment(&seg, "2", seed, "0.2");
    }
    let build = |db: &std::path::Path, jobs: &str| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_ringaug"));
        c.args(["build", "--input", seg.to_str().unwrap(), "--out", db.to_str().unwrap(), "--jobs", jobs])
            .stderr(std::process::Stdio::null());
        c
    };
    let one = dir.path().join("one");
    assert!(build(&one, "1").status().unwrap().success());
    let two = dir.path().join("two");
    let t0 = std::time::Instant::now();
    assert!(build(&two, "2").status().unwrap().success());
    let full = t0.elapsed();
    let reference = common::tree(&one);
    assert_eq!(reference.keys().collect::<Vec<_>>(), common::tree(&two).keys().collect::<Vec<_>>());
    for (k, v) in &common::tree(&two) {
        assert!(reference[k] == *v, "--jobs 1 vs 2: {k} differs");
    }
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    let mut interrupted = 0;
    let trials = 30;
    for trial in 0..trials {
        state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        let frac = (state >> 11) as f64 / (1u64 << 53) as f64;
        let db = dir.path().join(format!("kill{trial}"));
        let mut child = build(&db, "2").spawn().unwrap();
        std::thread::sleep(full.mul_f64(frac * 0.95));
        if child.try_wait().unwrap().is_none() {
            interrupted += 1;
        }
        child.kill().ok();
        child.wait().unwrap();
        // What a killed build left: `db info` never reports a segment that is not complete.
        if db.join("db.json").exists() {
            let out = ringaug(&["db", "info", db.to_str().unwrap(), "--json"]);
            assert!(out.status.success(), "trial {trial}: {}", String::from_utf8_lossy(&out.stderr));
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            let listed = v["segments"].as_u64().unwrap();
            let out = ringaug(&["sample", "--db", db.to_str().unwrap(), "--index", "0", "--no-rig"]);
            assert!(
                listed == 0 || out.status.success(),
                "trial {trial}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        assert!(build(&db, "2").status().unwrap().success(), "trial {trial}: the restarted build failed");
        let t = common::tree(&db);
        assert_eq!(
            reference.keys().collect::<Vec<_>>(),
            t.keys().collect::<Vec<_>>(),
            "trial {trial} (killed at {:.0}%): other files",
            frac * 95.0
        );
        for (k, v) in &t {
            assert!(reference[k] == *v, "trial {trial} (killed at {:.0}%): {k} differs", frac * 95.0);
        }
    }
    eprintln!("{interrupted} of {trials} builds were killed before they finished");
    assert!(interrupted >= trials / 2, "only {interrupted} of {trials} kills interrupted a build");
}

#[test]
fn inspect_png_of_a_frame_without_camera_images_draws_its_bev() {
    use prost::Message as _;
    let dir = tempfile::tempdir().unwrap();
    let seg = dir.path().join("seg");
    let out =
        ringaug(&["synth", "--out", seg.to_str().unwrap(), "--frames", "1", "--scale", "0.2", "--no-truth"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let src = std::fs::read_dir(&seg)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "tfrecord"))
        .unwrap();
    // The same frame with its camera images removed (as in LiDAR-only test files).
    let reader = ringaug_decode::tfrecord::open(&src, ringaug_decode::ReaderOptions::default()).unwrap();
    let lidar_only = dir.path().join("lidar_only.tfrecord");
    let mut w = ringaug_decode::RecordWriter::new(std::fs::File::create(&lidar_only).unwrap());
    for r in reader {
        let mut frame = ringaug_decode::proto::Frame::decode(r.unwrap().data.as_slice()).unwrap();
        frame.images.clear();
        w.write(&frame.encode_to_vec()).unwrap();
    }
    w.into_inner().unwrap();
    let png = dir.path().join("png");
    let out = ringaug(&["inspect", lidar_only.to_str().unwrap(), "--png", png.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no camera images"));
    let names: Vec<String> = std::fs::read_dir(&png)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        names.iter().any(|n| n.ends_with("_bev.png")) && !names.iter().any(|n| n.ends_with("_cameras.png")),
        "{names:?}"
    );
}

/// A fresh clone holds every tool the README names, and every `ringaug` subcommand in its shell
/// blocks answers `--help`.
#[test]
fn readme_commands_exist_in_a_fresh_clone() {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let dir = tempfile::tempdir().unwrap();
    let clone = dir.path().join("clone");
    let git = Command::new("git").args(["clone", "-q"]).arg(&repo).arg(&clone).output();
    let Ok(out) = git else {
        eprintln!("skipped: git is not installed");
        return;
    };
    if !out.status.success() {
        eprintln!(
            "skipped: {} is not a git checkout ({})",
            repo.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        return;
    }
    let readme = std::fs::read_to_string(clone.join("README.md")).unwrap();
    let mut in_shell = false;
    let mut subcommands = std::collections::BTreeSet::new();
    let mut tools = std::collections::BTreeSet::new();
    for line in readme.lines() {
        if line.starts_with("```") {
            in_shell = line.trim_start_matches('`').starts_with("sh");
            continue;
        }
        for (k, _) in line.match_indices("tools/") {
            let name: String =
                line[k..].chars().take_while(|c| c.is_ascii_alphanumeric() || "/_-.".contains(*c)).collect();
            let name = name.trim_end_matches('.').to_string();
            // mmdetection3d's own train/test scripts, run from its checkout in the PETR loop.
            let theirs = ["tools/train.py", "tools/test.py"].contains(&name.as_str());
            if name.len() > "tools/".len() && !theirs {
                tools.insert(name);
            }
        }
        if in_shell {
            let code = line.split('#').next().unwrap_or_default();
            let words: Vec<&str> = code.split_whitespace().collect();
            // `cargo run --release -p ringaug -- demo` names the subcommand after `--`.
            for w in words.windows(3) {
                if w[0] == "ringaug" && w[1] == "--" {
                    subcommands.insert(w[2].to_string());
                }
            }
            for w in words.windows(2) {
                if (w[0] == "ringaug" || w[0].ends_with("/ringaug"))
                    && !w[1].starts_with('-')
                    && w[1].chars().all(|c| c.is_ascii_lowercase() || c == '-')
                {
                    subcommands.insert(w[1].to_string());
                }
            }
        }
    }
    assert!(subcommands.len() >= 5, "{subcommands:?}");
    for sub in &subcommands {
        let mut args: Vec<&str> = vec![sub.as_str()];
        if sub == "db" {
            args.push("info");
        }
        args.push("--help");
        let out = ringaug(&args);
        assert!(out.status.success(), "README's `ringaug {sub}`: {}", String::from_utf8_lossy(&out.stderr));
    }
    for t in &tools {
        let p = clone.join(t);
        assert!(p.exists(), "README names {t}, which a fresh clone lacks");
        if p.extension().is_none() {
            use std::os::unix::fs::PermissionsExt as _;
            assert!(p.metadata().unwrap().permissions().mode() & 0o111 != 0, "{t} is not executable");
        }
    }
    eprintln!("README: {} subcommands, {} tools: {subcommands:?} {tools:?}", subcommands.len(), tools.len());
}

#[test]
fn test_all_without_the_sample_frame_stops_at_once_with_the_command_to_run() {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let out = Command::new("bash")
        .arg(repo.join("tools/test-all"))
        .env("RINGAUG_SAMPLE", "/nonexistent/pvps_data_one_frame.tfrecord")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("tools/fetch-sample") && err.lines().count() == 1, "{err}");
}

#[test]
fn a_full_disk_is_a_clear_error_and_leaves_the_previous_database_intact() {
    let dir = tempfile::tempdir().unwrap();
    let p = |s: &str| dir.path().join(s);
    for (seed, seg) in [("1", "seg_a"), ("2", "seg_b")] {
        let s = p(seg);
        synth_segment(&s, "2", seed, "0.2");
    }
    for (seg, db) in [("seg_a", "ref_a"), ("seg_b", "ref_b")] {
        let out = ringaug(&["build", "--input", p(seg).to_str().unwrap(), "--out", p(db).to_str().unwrap()]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let reference = common::tree(&p("ref_a"));
    let bytes = |t: &std::collections::BTreeMap<String, Vec<u8>>| t.values().map(Vec::len).sum::<usize>();
    // Room for the first database and half of the second (tmpfs counts whole 4 KiB pages).
    let pages = |n: usize| n.div_ceil(4096) * 4096;
    let room: usize =
        reference.values().map(|v| pages(v.len())).sum::<usize>() + bytes(&common::tree(&p("ref_b"))) / 2;
    let script = format!(
        "mount -t tmpfs -o size={room} tmpfs \"$MNT\"
         cp -r \"$REF_A\" \"$MNT/db\"
         set +e
         \"$BIN\" build --input \"$SEG_B\" --out \"$MNT/db\" 2> \"$OUT/build.stderr\"
         echo $? > \"$OUT/build.rc\"
         \"$BIN\" db info \"$MNT/db\" --json > \"$OUT/info.json\" 2> \"$OUT/info.stderr\"
         echo $? > \"$OUT/info.rc\"
         set -e
         cp -r \"$MNT/db\" \"$OUT/after\""
    );
    std::fs::create_dir_all(p("mnt")).unwrap();
    std::fs::create_dir_all(p("out")).unwrap();
    let bin = std::path::PathBuf::from(env!("CARGO_BIN_EXE_ringaug"));
    let env =
        [("MNT", p("mnt")), ("REF_A", p("ref_a")), ("SEG_B", p("seg_b")), ("OUT", p("out")), ("BIN", bin)];
    let env: Vec<(&str, &std::path::Path)> = env.iter().map(|(k, v)| (*k, v.as_path())).collect();
    let Some(out) = common::in_private_mount_namespace(&script, &env) else {
        eprintln!("skipped: this machine allows no private mount namespace (unshare -rm), so no small disk");
        return;
    };
    assert!(out.status.success(), "namespace script: {}", String::from_utf8_lossy(&out.stderr));
    let read = |f: &str| std::fs::read_to_string(p("out").join(f)).unwrap();
    let stderr = read("build.stderr");
    assert_ne!(read("build.rc").trim(), "0", "a build onto a full disk exited 0: {stderr}");
    assert!(stderr.contains("No space left on device"), "no words for a full disk: {stderr}");
    assert!(stderr.contains(p("mnt").join("db").to_str().unwrap()), "the error names no file: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    eprintln!(
        "full disk (exit {}): {}",
        read("build.rc").trim(),
        stderr.lines().filter(|l| l.contains("error")).collect::<Vec<_>>().join(" | ")
    );
    assert_eq!(read("info.rc").trim(), "0", "db info after the failed build: {}", read("info.stderr"));
    let info: serde_json::Value = serde_json::from_str(&read("info.json")).unwrap();
    assert_eq!(info["segments"].as_u64(), Some(1), "db info: {info}");
    // The previous database, byte for byte, and nothing half-written beside it.
    let after = common::tree(&p("out").join("after"));
    assert_eq!(reference.keys().collect::<Vec<_>>(), after.keys().collect::<Vec<_>>(), "{stderr}");
    for (k, v) in &after {
        assert!(reference[k] == *v, "{k} changed after the failed build");
    }
}

/// Waymo v2 input (issue 15): the same synthetic segment written as v1 and as v2 Parquet
/// components builds databases whose frames and objects are the same bytes (only the manifest's
/// and the scene index's `source` differ); bad v2 input is named, and the good segments beside
/// a bad one still build.
#[test]
fn v2_input_builds_the_same_database_as_v1_and_bad_v2_input_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    let s = |n: &str| p(n).to_str().unwrap().to_string();
    for (format, out) in [("v1", "v1"), ("v2", "v2")] {
        let args = [
            "synth",
            "--out",
            &s(out),
            "--frames",
            "2",
            "--seed",
            "4",
            "--scale",
            "0.25",
            "--no-truth",
            "--format",
            format,
        ];
        let o = ringaug(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let segment = "synth_0000000000000004_0002_025";
    assert!(!p("v2").join(format!("{segment}.tfrecord")).exists(), "v2 output holds no TFRecord");
    assert!(p("v2").join("camera_image").join(format!("{segment}.parquet")).is_file());
    for (input, db) in [("v1", "db1"), ("v2", "db2")] {
        let o = ringaug(&["build", "--input", &s(input), "--out", &s(db)]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    for f in ["scenes/X.pack", "objects/X.pack", "objects/X.json"] {
        let f = f.replace('X', segment);
        assert!(
            std::fs::read(p("db1").join(&f)).unwrap() == std::fs::read(p("db2").join(&f)).unwrap(),
            "{f} differs"
        );
    }
    let index = |db: &str| -> serde_json::Value {
        let mut v: serde_json::Value = serde_json::from_slice(
            &std::fs::read(p(db).join("scenes").join(format!("{segment}.json"))).unwrap(),
        )
        .unwrap();
        v.as_object_mut().unwrap().remove("source");
        v
    };
    assert_eq!(index("db1"), index("db2"));
    let o = ringaug(&["inspect", "--json", &s("v2")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["frames"].as_array().unwrap().len(), 2);

    // A truncated component: inspect and build name the file and the component.
    let cut = p("cut");
    copy_dir(&p("v2"), &cut);
    let image = cut.join("camera_image").join(format!("{segment}.parquet"));
    let bytes = std::fs::read(&image).unwrap();
    std::fs::write(&image, &bytes[..bytes.len() / 3]).unwrap();
    for args in [
        vec!["inspect", cut.to_str().unwrap()],
        vec!["build", "--input", cut.to_str().unwrap(), "--out", &s("db3")],
    ] {
        let o = ringaug(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains(&format!("{} (camera_image): not a readable Parquet file", image.display())),
            "{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
    // A segment missing a component beside a good one: the good one builds.
    let mixed = p("mixed");
    copy_dir(&p("v2"), &mixed);
    for c in ["camera_image", "camera_calibration", "vehicle_pose", "lidar_box"] {
        std::fs::copy(mixed.join(c).join(format!("{segment}.parquet")), mixed.join(c).join("broken.parquet"))
            .unwrap();
    }
    std::fs::remove_file(mixed.join("camera_calibration").join("broken.parquet")).unwrap();
    let o = ringaug(&["build", "--input", mixed.to_str().unwrap(), "--out", &s("db4")]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("segment broken: component camera_calibration is missing"), "{err}");
    let info = ringaug(&["db", "info", "--json", &s("db4")]);
    let info: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(info["segments"], 1);
}

fn copy_dir(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.path().is_dir() {
            copy_dir(&e.path(), &to.join(e.file_name()));
        } else {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

#[test]
fn bench_prints_every_figure_and_leaves_nothing_behind() {
    let dir = tempfile::tempdir().unwrap();
    synth_segment(dir.path(), "2", "4", "0.25");
    let seg = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "tfrecord"))
        .unwrap();
    let work = dir.path().join("work");
    std::fs::create_dir_all(&work).unwrap();
    let (seg, work_s) = (seg.to_str().unwrap(), work.to_str().unwrap());
    let args = ["bench", "--segment", seg, "--rounds", "1", "--scenes", "1", "--jobs", "2", "--work", work_s];
    let out = ringaug(&[&args[..], &["--json"]].concat());
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let figures = report["figures"].as_array().unwrap();
    let names: Vec<&str> = figures.iter().map(|f| f["what"].as_str().unwrap()).collect();
    assert_eq!(figures.len(), 9, "{names:?}");
    for f in figures {
        let one = f["one_core"].as_array().unwrap();
        let (fast, median) = (one[0].as_f64().unwrap(), one[1].as_f64().unwrap());
        assert!(fast.is_finite() && fast > 0.0 && median > 0.0, "{f}");
    }
    assert_eq!(report["frames"], 2);
    assert_eq!(report["ratios"].as_array().unwrap().len(), 4);
    // The scratch folder is gone, databases and epochs with it.
    assert_eq!(std::fs::read_dir(&work).unwrap().count(), 0);
    // Bad input: a named error, exit 2.
    let missing = dir.path().join("no-such-db");
    let out = ringaug(&["bench", "--db", missing.to_str().unwrap(), "--work", work_s]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("no-such-db"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = ringaug(&["bench", "--db", missing.to_str().unwrap(), "--only", "build", "--work", work_s]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--only build needs a segment"));
}
