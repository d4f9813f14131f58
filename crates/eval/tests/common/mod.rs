//! Helpers shared by the integration tests.
#![allow(dead_code, missing_docs)]

use ringaug_eval::{BoxKind, BoxSet, DetBox, DetectionClass, Sample};

pub fn quat(yaw: f64) -> [f64; 4] {
    [(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()]
}

pub fn gt(class: DetectionClass, x: f64, y: f64) -> DetBox {
    DetBox {
        translation: [x, y, 1.0],
        size: [2.0, 4.0, 1.5],
        rotation: quat(0.3),
        class,
        score: None,
        num_pts: Some(10),
    }
}

pub fn pred(class: DetectionClass, x: f64, y: f64, score: f64) -> DetBox {
    DetBox { score: Some(score), num_pts: None, ..gt(class, x, y) }
}

pub fn set(kind: BoxKind, samples: Vec<(&str, Vec<DetBox>)>) -> BoxSet {
    BoxSet {
        file: match kind {
            BoxKind::GroundTruth => "gt.json".into(),
            BoxKind::Prediction => "pred.json".into(),
        },
        kind,
        meta: None,
        samples: samples
            .into_iter()
            .map(|(token, boxes)| Sample { token: token.to_owned(), boxes })
            .collect(),
    }
}

pub fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}
