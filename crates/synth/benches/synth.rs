//! Synthetic segment generation speed: one camera render, one TOP sweep, one whole frame, and
//! the target case (a 20-frame segment at scale 0.5, TFRecord and truth).
//!
//! Run: `cargo bench -p ringaug-synth --bench synth`.
#![allow(clippy::unwrap_used, missing_docs)]

use divan::{Bencher, black_box};
use ringaug_synth::{SceneGeometry, SensorRig, SynthConfig, World, generate_segment, render, simulate_frame};

fn main() {
    divan::main();
}

/// FRONT camera at scale 0.5 (960×640), full scene.
#[divan::bench(sample_count = 10)]
fn render_front_scale_0_5(b: Bencher) {
    let world = World::generate(1, 2.0);
    let rig = SensorRig::waymo_sample(0.5).unwrap();
    let objects = world.objects_at(0.05);
    let scene = SceneGeometry::new(&world.statics, &objects, world.seed);
    let pose = world.world_from_vehicle(0.05);
    b.bench(|| black_box(render(&scene, rig.cameras[0].0, &rig.cameras[0].1, &pose)));
}

/// One frame: five cameras at scale 0.5 and five LiDARs, labels (no file writing).
#[divan::bench(sample_count = 5)]
fn simulate_frame_scale_0_5(b: Bencher) {
    let world = World::generate(1, 2.0);
    let rig = SensorRig::waymo_sample(0.5).unwrap();
    let cfg = SynthConfig::default();
    b.bench(|| black_box(simulate_frame(&world, &rig, &cfg, 3).unwrap()));
}

/// The target: `ringaug synth --frames 20 --scale 0.5` with truth.
#[divan::bench(sample_count = 1, sample_size = 1)]
fn segment_20_frames_scale_0_5(b: Bencher) {
    let dir = tempfile::tempdir().unwrap();
    let cfg = SynthConfig { frames: 20, scale: 0.5, ..SynthConfig::default() };
    b.bench(|| black_box(generate_segment(dir.path(), &cfg).unwrap()));
}
