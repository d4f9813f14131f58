//! Throughput of the evaluator on a synthetic 2000-frame set (~50k GT, ~60k predictions), and on
//! ten times that (the time should grow tenfold, not more: `evaluate` at 2000 vs 20000 frames).

use ringaug_eval::{BoxKind, BoxSet, DetBox, DetectionClass, EvalConfig, Sample, evaluate};

fn main() {
    divan::main();
}

/// A small deterministic generator (SplitMix64), so the bench needs no RNG crate.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn boxed(class: DetectionClass, x: f64, y: f64, yaw: f64, score: Option<f64>) -> DetBox {
    DetBox {
        translation: [x, y, 1.0],
        size: [2.0, 4.5, 1.6],
        rotation: [(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()],
        class,
        score,
        num_pts: Some(10),
    }
}

fn data(frames: usize) -> (BoxSet, BoxSet) {
    let mut rng = Rng(7);
    let (mut gs, mut ps) = (Vec::new(), Vec::new());
    for f in 0..frames {
        let token = format!("frame{f:05}");
        let (mut g, mut p) = (Vec::new(), Vec::new());
        for k in 0..25 {
            let class = DetectionClass::ALL[k % 3];
            let (x, y, yaw) = (rng.next() * 140.0 - 70.0, rng.next() * 140.0 - 70.0, rng.next() * 6.0);
            g.push(boxed(class, x, y, yaw, None));
            if rng.next() < 0.8 {
                let s = rng.next();
                p.push(boxed(class, x + rng.next() * 2.0 - 1.0, y + rng.next() * 2.0 - 1.0, yaw, Some(s)));
            }
        }
        while p.len() < 30 {
            let class = DetectionClass::ALL[p.len() % 3];
            p.push(boxed(
                class,
                rng.next() * 140.0 - 70.0,
                rng.next() * 140.0 - 70.0,
                0.0,
                Some(rng.next() * 0.5),
            ));
        }
        gs.push(Sample { token: token.clone(), boxes: g });
        ps.push(Sample { token, boxes: p });
    }
    let set = |kind, samples| BoxSet { file: "bench".into(), kind, meta: None, samples };
    (set(BoxKind::GroundTruth, gs), set(BoxKind::Prediction, ps))
}

#[divan::bench(args = [2000, 20000], sample_count = 5)]
fn evaluate_frames(bencher: divan::Bencher, frames: usize) {
    let (gt, pred) = data(frames);
    let cfg = EvalConfig { keep_curves: false, ..EvalConfig::default() };
    bencher.bench(|| evaluate(&gt, &pred, &cfg).map(|r| r.overall.nds_star));
}

#[divan::bench(sample_count = 10)]
fn parse_2000_frames(bencher: divan::Bencher) {
    let (_, pred) = data(2000);
    let mut text = String::from("{\"meta\": {}, \"results\": {");
    for (i, s) in pred.samples.iter().enumerate() {
        if i > 0 {
            text.push(',');
        }
        text.push_str(&format!("\"{}\": [", s.token));
        for (j, b) in s.boxes.iter().enumerate() {
            if j > 0 {
                text.push(',');
            }
            text.push_str(&format!(
                "{{\"translation\": {:?}, \"size\": {:?}, \"rotation\": {:?}, \"detection_name\": \"{}\", \"detection_score\": {}}}",
                b.translation, b.size, b.rotation, b.class, b.score.unwrap_or(0.0)
            ));
        }
        text.push(']');
    }
    text.push_str("}}");
    bencher.bench(|| ringaug_eval::parse_str(&text, "bench", BoxKind::Prediction).map(|s| s.num_boxes()));
}
