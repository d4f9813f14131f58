//! The GPU path of the rig re-render against the CPU path, its reference: the same stored raw
//! scene re-rendered from moved rigs by both, with the static scenes of its neighbouring frames
//! (the default sources) into the holes. Run with `--features gpu`; without an adapter the
//! test says so and passes, unless `RINGAUG_REQUIRE_GPU=1` (CI, with Mesa's lavapipe) makes a
//! missing adapter a failure.
#![cfg(feature = "gpu")]
#![allow(clippy::unwrap_used, missing_docs)]

mod common;

use common::fixture::long_database;
use ringaug_recompose::CameraRgbd;
use ringaug_recompose::gpu::{GpuRewarp, RingJob};
use ringaug_recompose::{
    Database, Neighbours, RewarpParams, Rewarped, RgbdView, RigConfig, RigMotion, rewarp_ring_with,
};

fn device() -> Option<GpuRewarp> {
    match GpuRewarp::new() {
        Ok(g) => Some(g),
        Err(e) if std::env::var("RINGAUG_REQUIRE_GPU").as_deref() != Ok("1") => {
            eprintln!("skipped: {e}");
            None
        }
        Err(e) => panic!("RINGAUG_REQUIRE_GPU=1 but {e}"),
    }
}

/// Per camera: (pixels whose colour differs by more than 2/255 in some channel, pixels with
/// depth on both paths whose depths differ by more than 1%, pixels with depth on both,
/// pixels whose observed flags differ, pixels whose ids differ), and the pixel count.
fn compare(cpu: &Rewarped, gpu: &Rewarped) -> [usize; 6] {
    let n = cpu.depth.len();
    let colour = cpu
        .rgb
        .chunks_exact(3)
        .zip(gpu.rgb.chunks_exact(3))
        .filter(|(a, b)| a.iter().zip(b.iter()).any(|(x, y)| x.abs_diff(*y) > 2));
    let both: Vec<(f32, f32)> = cpu
        .depth
        .iter()
        .zip(&gpu.depth)
        .filter(|(a, b)| **a > 0.0 && **b > 0.0)
        .map(|(a, b)| (*a, *b))
        .collect();
    let depth_off = both.iter().filter(|(a, b)| (a - b).abs() > 0.01 * a).count();
    let observed = cpu.observed.iter().zip(&gpu.observed).filter(|(a, b)| a != b).count();
    let ids = cpu.ids.iter().zip(&gpu.ids).filter(|(a, b)| a != b).count();
    [colour.count(), depth_off, both.len(), observed, ids, n]
}

#[test]
fn gpu_matches_cpu() {
    let Some(gpu) = device() else { return };
    println!("adapter: {}", gpu.adapter());
    let db = Database::open(&long_database()).unwrap();
    let (index, rig) = (10, RigConfig::default());
    let scene = db.load_scene(index, false).unwrap();
    let views: Vec<RgbdView> = scene.cameras.iter().map(CameraRgbd::view).collect();
    let statics: Vec<CameraRgbd> = [index - 2, index + 2]
        .iter()
        .flat_map(|j| db.static_views(*j, index, rig.neighbour_decimation).unwrap())
        .collect();
    let frames: Vec<RgbdView> = statics.iter().map(CameraRgbd::view).collect();
    let boxes: Vec<ringaug_geometry::Box3> = scene.movable.iter().map(|(_, b, _)| *b).collect();
    let neighbours = Neighbours { views: &frames, objects: &boxes, decimation: rig.neighbour_decimation };
    let params = RewarpParams::default();
    let motions = [
        ("p+1 r-1 f+1", RigMotion { pitch_deg: 1.0, roll_deg: -1.0, forward_m: 1.0, ..RigMotion::default() }),
        ("pitch +2", RigMotion { pitch_deg: 2.0, ..RigMotion::default() }),
        ("roll -2", RigMotion { roll_deg: -2.0, ..RigMotion::default() }),
        ("fwd -2", RigMotion { forward_m: -2.0, ..RigMotion::default() }),
    ];
    let jobs: Vec<RingJob> = motions
        .iter()
        .map(|(_, m)| RingJob { views: &views, neighbours, motion: m, ground: &scene.ground })
        .collect();
    // All four rings in one submission.
    let batched = gpu.rewarp_rings(&jobs, &params).unwrap();
    let (mut worst_colour, mut worst_depth, mut worst_observed) = (0f64, 0f64, 0f64);
    let mut total = [0usize; 6];
    println!(
        "per camera: colour off by > 2/255 · depth off by > 1% (of pixels with depth on both) · observed differs · id differs"
    );
    for ((name, motion), ring) in motions.iter().zip(&batched) {
        let cpu = rewarp_ring_with(&views, &neighbours, motion, &scene.ground, &params).unwrap();
        let mut line = format!("  {name:12}");
        for (c, g) in cpu.iter().zip(ring) {
            let r = compare(c, g);
            let share = |k: usize, of: usize| r[k] as f64 / r[of].max(1) as f64;
            worst_colour = worst_colour.max(share(0, 5));
            worst_depth = worst_depth.max(share(1, 2));
            worst_observed = worst_observed.max(share(3, 5));
            line += &format!(
                " | {:.3}% {:.3}% {:.3}% {:.3}%",
                100.0 * share(0, 5),
                100.0 * share(1, 2),
                100.0 * share(3, 5),
                100.0 * share(4, 5)
            );
            for (t, v) in total.iter_mut().zip(r) {
                *t += v;
            }
            assert_eq!(c.stats.unfilled, 0);
            assert_eq!(g.stats.unfilled, 0, "{name}: the GPU path left holes");
        }
        println!("{line}");
    }
    println!(
        "all {} pixels of {} cameras: colour {:.4}% · depth {:.4}% (of {}) · observed {:.4}% · ids {:.4}%; worst camera: colour {:.3}%, depth {:.3}%, observed {:.3}%",
        total[5],
        motions.len() * views.len(),
        100.0 * total[0] as f64 / total[5] as f64,
        100.0 * total[1] as f64 / total[2] as f64,
        total[2],
        100.0 * total[3] as f64 / total[5] as f64,
        100.0 * total[4] as f64 / total[5] as f64,
        100.0 * worst_colour,
        100.0 * worst_depth,
        100.0 * worst_observed,
    );
    // The bar: in every camera ≥ 99.5% of pixels within 2/255 and of depths within 1%.
    assert!(worst_colour <= 0.005, "colour: {worst_colour}");
    assert!(worst_depth <= 0.005, "depth: {worst_depth}");
    assert!(worst_observed <= 0.005, "observed: {worst_observed}");
    // One ring alone gives what the batch gave for it.
    let single = gpu.rewarp_ring_with(&views, &neighbours, &motions[0].1, &scene.ground, &params).unwrap();
    assert_eq!(single, batched[0]);
}
