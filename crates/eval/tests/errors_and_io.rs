//! Bad input gives errors naming the sample and box, never a panic; files and plots round-trip.

mod common;

use ringaug_eval::{
    BoxKind, BoxProblem, EvalConfig, EvalError, evaluate, load_gt, load_pred, parse_str, write_plots,
};

const GOOD: &str = r#"{"translation": [10.0, 1.0, 0.5], "size": [2.0, 4.0, 1.5], "rotation": [1.0, 0.0, 0.0, 0.0], "detection_name": "vehicle", "detection_score": 0.5}"#;

fn file_with(sample: &str, boxes: &[&str]) -> String {
    format!(
        r#"{{"meta": {{"use_camera": true}}, "results": {{"ok": [{GOOD}], "{sample}": [{}]}}}}"#,
        boxes.join(", ")
    )
}

/// Parses predictions whose sample `bad` has `GOOD` then `box_text`; expects an error naming
/// sample `bad` and box 1.
fn bad_box(box_text: &str) -> EvalError {
    let text = file_with("bad", &[GOOD, box_text]);
    let err = parse_str(&text, "pred.json", BoxKind::Prediction).expect_err("must fail");
    let msg = err.to_string();
    assert!(msg.contains("\"bad\"") && msg.contains("box 1") && msg.contains("pred.json"), "{msg}");
    err
}

fn problem(err: EvalError) -> BoxProblem {
    match err {
        EvalError::BadBox { sample, index, problem, .. } => {
            assert_eq!((sample.as_str(), index), ("bad", 1));
            problem
        }
        other => panic!("expected BadBox, got {other:?}"),
    }
}

#[test]
fn malformed_json_is_an_error() {
    for text in ["{", "[]", r#"{"meta": {}}"#, r#"{"results": []}"#, "", r#"{"results": {"a": [1, 2]}}"#] {
        let err = parse_str(text, "gt.json", BoxKind::GroundTruth).expect_err(text);
        assert!(err.to_string().contains("gt.json"), "{err}");
    }
}

#[test]
fn malformed_box_names_sample_and_box() {
    let p = problem(bad_box(
        r#"{"translation": [1.0, 2.0], "size": [1, 1, 1], "rotation": [1, 0, 0, 0], "detection_name": "vehicle", "detection_score": 0.1}"#,
    ));
    assert!(matches!(p, BoxProblem::Malformed(_)), "{p:?}");
    let p = problem(bad_box(r#"{"size": [1, 1, 1]}"#));
    assert!(matches!(p, BoxProblem::Malformed(_)), "{p:?}");
}

#[test]
fn unknown_class() {
    let p = problem(bad_box(&GOOD.replace("vehicle", "car")));
    assert_eq!(p, BoxProblem::UnknownClass("car".into()));
}

#[test]
fn nan_and_infinite_values() {
    // JSON has no NaN: Python's json.dump writes the bare word, which is malformed JSON.
    let p = problem(bad_box(&GOOD.replace("10.0", "NaN")));
    assert!(matches!(p, BoxProblem::Malformed(_)), "{p:?}");
    let p = problem(bad_box(&GOOD.replace("10.0", "Infinity")));
    assert!(matches!(p, BoxProblem::Malformed(_)), "{p:?}");
    let p = problem(bad_box(&GOOD.replace("10.0", "1e999")));
    assert!(matches!(p, BoxProblem::Malformed(_) | BoxProblem::NonFinite { .. }), "{p:?}");
}

#[test]
fn non_unit_quaternion_size_and_score() {
    let p = problem(bad_box(&GOOD.replace("[1.0, 0.0, 0.0, 0.0]", "[0.0, 0.0, 0.0, 1.3]")));
    assert!(matches!(p, BoxProblem::NonUnitQuaternion { .. }), "{p:?}");
    let p = problem(bad_box(&GOOD.replace("[2.0, 4.0, 1.5]", "[2.0, 0.0, 1.5]")));
    assert_eq!(p, BoxProblem::NonPositiveSize { axis: 1, value: 0.0 });
    let p = problem(bad_box(&GOOD.replace(", \"detection_score\": 0.5", "")));
    assert_eq!(p, BoxProblem::MissingScore);
    let p = problem(bad_box(&GOOD.replace("0.5}", "-0.5}")));
    assert_eq!(p, BoxProblem::NegativeScore(-0.5));
    // GT need no score.
    let gt = file_with("s", &[&GOOD.replace(", \"detection_score\": 0.5", "")]);
    assert!(parse_str(&gt, "gt.json", BoxKind::GroundTruth).is_ok());
}

#[test]
fn too_many_predictions_in_a_sample() {
    let boxes = vec![GOOD; 501];
    let text = file_with("crowded", &boxes);
    let err = parse_str(&text, "pred.json", BoxKind::Prediction).expect_err("501 > 500");
    assert!(matches!(err, EvalError::TooManyBoxes { count: 501, .. }), "{err:?}");
    assert!(err.to_string().contains("\"crowded\"") && err.to_string().contains("box 500"));
    let ok = vec![GOOD; 500];
    assert!(parse_str(&file_with("full", &ok), "pred.json", BoxKind::Prediction).is_ok());
    // The limit is on predictions only.
    assert!(parse_str(&text, "gt.json", BoxKind::GroundTruth).is_ok());
}

#[test]
fn duplicate_sample_tokens() {
    let text = format!(r#"{{"results": {{"a": [{GOOD}], "a": []}}}}"#);
    let err = parse_str(&text, "pred.json", BoxKind::Prediction).expect_err("duplicate");
    assert!(matches!(err, EvalError::DuplicateSample { .. }), "{err:?}");
}

#[test]
fn prediction_sample_absent_from_gt() {
    let gt = parse_str(&file_with("s", &[]), "gt.json", BoxKind::GroundTruth).expect("gt");
    let pred = parse_str(&file_with("t", &[GOOD]), "pred.json", BoxKind::Prediction).expect("pred");
    let err = evaluate(&gt, &pred, &EvalConfig::default()).expect_err("unknown sample");
    let msg = err.to_string();
    assert!(
        matches!(err, EvalError::UnknownSample { .. }) && msg.contains("\"t\"") && msg.contains("box 0"),
        "{msg}"
    );
}

#[test]
fn order_is_kept() {
    let text = r#"{"results": {"z": [], "a": [], "m": []}}"#;
    let s = parse_str(text, "gt.json", BoxKind::GroundTruth).expect("parses");
    let tokens: Vec<&str> = s.samples.iter().map(|s| s.token.as_str()).collect();
    assert_eq!(tokens, ["z", "a", "m"]);
}

#[test]
fn files_and_plots() {
    let dir = tempfile::tempdir().expect("tempdir");
    let gt_text = file_with("s", &[&GOOD.replace("10.0", "12.0"), GOOD]);
    let pred_text = file_with("s", &[GOOD]);
    std::fs::write(dir.path().join("gt.json"), gt_text).expect("write");
    std::fs::write(dir.path().join("pred.json"), pred_text).expect("write");
    let gt = load_gt(dir.path().join("gt.json")).expect("gt");
    let pred = load_pred(dir.path().join("pred.json")).expect("pred");
    let r = evaluate(&gt, &pred, &EvalConfig::default()).expect("evaluates");
    let out = dir.path().join("out");
    let files = write_plots(&r, &out).expect("plots");
    assert_eq!(files.len(), 7);
    for f in &files[1..] {
        let img = image::open(f).expect("png decodes");
        assert_eq!(img.width(), 720);
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).expect("read"))
            .expect("json");
    assert!(json["nds_star"].is_number());
    let (gt2, pred2) = ringaug_eval::load_gt_pred(dir.path().join("gt.json"), dir.path().join("pred.json"))
        .expect("both load");
    assert_eq!((gt2, pred2), (gt, pred));
    let missing = load_gt(dir.path().join("nope.json")).expect_err("missing file");
    assert!(matches!(missing, EvalError::Io { .. }));
}
