//! Hand-computed cases of the metric.

mod common;

use std::sync::Arc;

use common::{close, gt, pred, quat, set};
use ringaug_eval::algo::{np_interp, recall_grid};
use ringaug_eval::{AzimuthFov, BoxKind, ClassRange, DetectionClass::*, EvalConfig, Visibility, evaluate};

const TOL: f64 = 1e-12;

/// Ten GT per class over two samples, each predicted exactly.
fn perfect() -> (ringaug_eval::BoxSet, ringaug_eval::BoxSet) {
    let mut g = vec![Vec::new(), Vec::new()];
    let mut p = vec![Vec::new(), Vec::new()];
    for (k, class) in [Vehicle, Pedestrian, Cyclist].into_iter().enumerate() {
        for i in 0..10 {
            let (x, y) = (5.0 + 4.0 * i as f64, 3.0 * k as f64);
            g[i % 2].push(gt(class, x, y));
            p[i % 2].push(pred(class, x, y, 0.5 + 0.04 * i as f64));
        }
    }
    let (g1, g0) = (g.pop().unwrap_or_default(), g.pop().unwrap_or_default());
    let (p1, p0) = (p.pop().unwrap_or_default(), p.pop().unwrap_or_default());
    (
        set(BoxKind::GroundTruth, vec![("a", g0), ("b", g1)]),
        set(BoxKind::Prediction, vec![("a", p0), ("b", p1)]),
    )
}

#[test]
fn perfect_predictions_score_one() {
    let (g, p) = perfect();
    let r = evaluate(&g, &p, &EvalConfig::default()).expect("evaluates");
    for c in &r.overall.classes {
        assert_eq!(c.num_gt, 10);
        for ap in c.ap_by_threshold {
            assert!(close(ap, 1.0, TOL), "{c:?}");
        }
        assert!(close(c.ate, 0.0, TOL) && close(c.ase, 0.0, TOL) && close(c.aoe, 0.0, TOL));
    }
    assert!(close(r.overall.map, 1.0, TOL));
    assert!(close(r.overall.nds_star, 1.0, TOL));
    // All boxes are within 0-30 m except x >= 30.
    let near = r.band("0-30").expect("band");
    assert_eq!(near.classes[0].num_gt, 7);
    assert!(close(near.nds_star, 1.0, TOL));
    let json: serde_json::Value = serde_json::from_str(&r.to_json()).expect("json");
    for k in ["map", "mate", "mase", "maoe", "nds_star"] {
        assert!(json[k].is_number(), "{k}");
    }
    assert!(json["per_class"]["vehicle"]["ap_by_threshold"]["0.5"].is_number());
    assert!(json["distance_bands"]["50-inf"]["nds_star"].is_number());
    assert!(r.to_table().contains("NDS*"));
}

#[test]
fn known_offsets_give_known_errors() {
    // Every prediction 0.3 m off in x, yaw off by 0.2 rad, height halved.
    let g =
        set(BoxKind::GroundTruth, vec![("s", (0..5).map(|i| gt(Vehicle, 10.0 * i as f64, 1.0)).collect())]);
    let p = set(
        BoxKind::Prediction,
        vec![(
            "s",
            (0..5)
                .map(|i| {
                    let mut b = pred(Vehicle, 10.0 * i as f64 + 0.3, 1.0, 0.9 - 0.1 * i as f64);
                    b.rotation = quat(0.5);
                    b.size[2] *= 0.5;
                    b
                })
                .collect(),
        )],
    );
    let r = evaluate(&g, &p, &EvalConfig::default()).expect("evaluates");
    let v = r.overall.class(Vehicle).expect("vehicle");
    assert!(close(v.ate, 0.3, 1e-9), "ate {}", v.ate);
    assert!(close(v.ase, 0.5, 1e-9), "ase {}", v.ase);
    assert!(close(v.aoe, 0.2, 1e-9), "aoe {}", v.aoe);
    assert!(v.ap_by_threshold.iter().all(|&a| close(a, 1.0, TOL)));
    // Classes without GT: AP 0 and errors 1, still averaged in.
    let ped = r.overall.class(Pedestrian).expect("pedestrian");
    assert_eq!((ped.ap, ped.ate, ped.ase, ped.aoe), (0.0, 1.0, 1.0, 1.0));
    assert!(close(r.overall.map, 1.0 / 3.0, TOL));
    assert!(close(r.overall.mate, (0.3 + 2.0) / 3.0, 1e-9));
    let expect = (1.0 + (1.0 - (2.3 / 3.0)) + (1.0 - 2.5 / 3.0) + (1.0 - 2.2 / 3.0)) / 6.0;
    assert!(close(r.overall.nds_star, expect, 1e-9));
}

#[test]
fn threshold_is_strict() {
    // Offset exactly 0.5 m: no match at 0.5 m, a match at 1, 2 and 4 m.
    let g = set(BoxKind::GroundTruth, vec![("s", vec![gt(Pedestrian, 10.0, 0.0)])]);
    let p = set(BoxKind::Prediction, vec![("s", vec![pred(Pedestrian, 10.5, 0.0, 0.8)])]);
    let r = evaluate(&g, &p, &EvalConfig::default()).expect("evaluates");
    let c = r.overall.class(Pedestrian).expect("pedestrian");
    assert_eq!(c.ap_by_threshold[0], 0.0);
    assert!(c.ap_by_threshold[1..].iter().all(|&a| close(a, 1.0, TOL)));
    assert!(close(c.ate, 0.5, TOL));
}

#[test]
fn equal_scores_later_prediction_goes_first() {
    // A (first in file) is closer, B (later) has the same score: B is matched, A is a duplicate.
    let g = set(BoxKind::GroundTruth, vec![("s", vec![gt(Cyclist, 10.0, 0.0)])]);
    let p = set(
        BoxKind::Prediction,
        vec![("s", vec![pred(Cyclist, 10.1, 0.0, 0.7), pred(Cyclist, 10.3, 0.0, 0.7)])],
    );
    let r = evaluate(&g, &p, &EvalConfig::default()).expect("evaluates");
    let c = r.overall.class(Cyclist).expect("cyclist");
    assert!(close(c.ate, 0.3, 1e-12), "ate {}", c.ate);
    // Precision 1 up to recall 1, where the FP's 0.5 is taken (numpy's equal-x rule).
    let expect = (89.0 * 0.9 + 0.4) / 90.0 / 0.9;
    assert!(close(c.ap_by_threshold[2], expect, 1e-12), "{}", c.ap_by_threshold[2]);
}

#[test]
fn tp_errors_weight_high_scores() {
    // Errors [1, 0, 0, 0] in score order: ATE ~0.568, not 0.25 (docs/nds.md#tp-errors).
    let g =
        set(BoxKind::GroundTruth, vec![("s", (0..4).map(|i| gt(Vehicle, 10.0 * i as f64, 0.0)).collect())]);
    let p = set(
        BoxKind::Prediction,
        vec![(
            "s",
            (0..4)
                .map(|i| {
                    pred(Vehicle, 10.0 * i as f64 + if i == 0 { 1.0 } else { 0.0 }, 0.0, 0.9 - 0.1 * i as f64)
                })
                .collect(),
        )],
    );
    let r = evaluate(&g, &p, &EvalConfig::default()).expect("evaluates");
    let v = r.overall.class(Vehicle).expect("vehicle");
    assert!(close(v.ate, 0.568, 1e-3), "ate {}", v.ate);
}

#[test]
fn low_recall_gives_error_one() {
    // One of twenty GT found: recall 0.05 < 0.11, so TP errors are 1 and AP 0.
    let g =
        set(BoxKind::GroundTruth, vec![("s", (0..20).map(|i| gt(Vehicle, 3.0 * i as f64, 0.0)).collect())]);
    let p = set(BoxKind::Prediction, vec![("s", vec![pred(Vehicle, 0.0, 0.0, 0.9)])]);
    let r = evaluate(&g, &p, &EvalConfig::default()).expect("evaluates");
    let v = r.overall.class(Vehicle).expect("vehicle");
    assert_eq!((v.ap, v.ate), (0.0, 1.0));
}

#[test]
fn range_points_and_camera_filters() {
    let mut zero = gt(Vehicle, 20.0, 0.0);
    zero.num_pts = Some(0);
    let mut unknown = gt(Vehicle, 25.0, 0.0);
    unknown.num_pts = None;
    let behind = gt(Vehicle, -20.0, 0.0);
    let far = gt(Vehicle, 80.0, 0.0);
    let g = set(BoxKind::GroundTruth, vec![("s", vec![gt(Vehicle, 10.0, 0.0), zero, unknown, behind, far])]);
    let p = set(BoxKind::Prediction, vec![("s", vec![pred(Vehicle, 80.0, 0.0, 0.9)])]);
    let r = evaluate(&g, &p, &EvalConfig::default()).expect("evaluates");
    let v = r.overall.class(Vehicle).expect("vehicle");
    // Beyond 75 m: dropped (GT and prediction); zero points: dropped; unknown points: kept.
    assert_eq!((v.num_gt, v.num_pred), (3, 0));
    let rig = AzimuthFov::from_degrees([("FRONT", 0.0, 50.0), ("LEFT", 90.0, 50.0)]).expect("rig");
    assert!(rig.sees([10.0, 1.0, 0.0]) && !rig.sees([-20.0, 0.0, 0.0]) && rig.sees([0.0, 5.0, 0.0]));
    let cfg = EvalConfig {
        visibility: Some(Arc::new(rig)),
        min_num_pts: None,
        range: ClassRange::parse("vehicle=90").expect("range"),
        ..EvalConfig::default()
    };
    let r = evaluate(&g, &p, &cfg).expect("evaluates");
    let v = r.overall.class(Vehicle).expect("vehicle");
    assert_eq!((v.num_gt, v.num_pred), (4, 1));
    assert!(r.overall.class(Vehicle).is_some_and(|c| c.ap_by_threshold[0] > 0.0));
}

#[test]
fn range_spec_parses() {
    assert_eq!(ClassRange::parse("50").expect("one").range_m, [50.0; 3]);
    assert_eq!(
        ClassRange::parse("vehicle=75,pedestrian=50,cyclist=40").expect("per class").range_m,
        [75.0, 50.0, 40.0]
    );
    assert_eq!(ClassRange::parse("cyclist=30").expect("partial").range_m, [75.0, 75.0, 30.0]);
    assert!(ClassRange::parse("car=50").is_err());
    assert!(ClassRange::parse("-3").is_err());
    assert!(ClassRange::parse("far").is_err());
}

#[test]
fn numpy_grid_and_interp_rules() {
    let g = recall_grid();
    assert_eq!(g[100], 1.0);
    assert_ne!(g[35], 35.0 / 100.0);
    assert_eq!(g[35], 35.0 * 0.01);
    let xp = [0.2, 0.5, 0.5, 0.8];
    let fp = [1.0, 0.8, 0.4, 0.3];
    assert_eq!(np_interp(0.1, &xp, &fp, 9.0, 0.0), 9.0);
    assert_eq!(np_interp(0.9, &xp, &fp, 9.0, 0.0), 0.0);
    // Equal to a plateau: the last element of the run; just below: towards the first.
    assert_eq!(np_interp(0.5, &xp, &fp, 9.0, 0.0), 0.4);
    assert!(close(np_interp(0.35, &xp, &fp, 9.0, 0.0), 0.9, 1e-15));
    assert!(close(np_interp(0.65, &xp, &fp, 9.0, 0.0), 0.35, 1e-15));
    assert_eq!(np_interp(0.8, &xp, &fp, 9.0, 0.0), 0.3);
    assert_eq!(np_interp(0.5, &[0.5], &[7.0], 1.0, 2.0), 7.0);
}

#[test]
fn empty_data_scores_zero() {
    let g = set(BoxKind::GroundTruth, vec![("s", vec![])]);
    let p = set(BoxKind::Prediction, vec![]);
    let r = evaluate(&g, &p, &EvalConfig::default()).expect("evaluates");
    assert_eq!((r.overall.map, r.overall.mate, r.overall.nds_star), (0.0, 1.0, 0.0));
}

#[test]
fn example_rig_loads() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/data/waymo_five_cameras_example.json");
    let rig = AzimuthFov::load(path).expect("rig loads");
    assert_eq!(rig.cameras.len(), 5);
    // ~230 degrees: ahead and beside are seen, behind is not.
    assert!(rig.sees([30.0, 0.0, 1.0]) && rig.sees([0.0, -20.0, 1.0]) && rig.sees([-5.0, 20.0, 1.0]));
    assert!(!rig.sees([-30.0, 0.0, 1.0]) && !rig.sees([-30.0, -20.0, 1.0]));
    assert!(AzimuthFov::from_json_str(r#"{"cameras": []}"#).is_err());
    assert!(
        AzimuthFov::from_json_str(r#"{"cameras": [{"name": "A", "yaw_deg": 0, "hfov_deg": -3}]}"#).is_err()
    );
}

#[test]
fn score_zero_counts_for_ap_not_for_tp_errors() {
    // docs/nds.md#edge-cases: one perfect match with score 0 gives AP 1 but ATE 1 (confidence 0 is "no
    // recall" for the TP range).
    let g = set(BoxKind::GroundTruth, vec![("s", vec![gt(Vehicle, 10.0, 0.0)])]);
    let p = set(BoxKind::Prediction, vec![("s", vec![pred(Vehicle, 10.0, 0.0, 0.0)])]);
    let r = evaluate(&g, &p, &EvalConfig::default()).expect("evaluates");
    let v = r.overall.class(Vehicle).expect("vehicle");
    assert!(close(v.ap, 1.0, TOL));
    assert_eq!((v.ate, v.ase, v.aoe), (1.0, 1.0, 1.0));
}
