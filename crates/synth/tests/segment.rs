//! A synthetic segment, decoded with the project's own decoder, checked against the world's
//! truth: labels and calibrations round-trip, images agree with labels, LiDAR points lie on the
//! true surfaces, and the bytes are a function of the seed.
#![allow(clippy::unwrap_used, missing_docs)]

use ringaug_decode::{CameraName, FrameReader, ReaderOptions, RingFrame, point_cloud};
use ringaug_geometry::{Point3, Projection, World as WorldFrame};
use ringaug_synth::{SceneGeometry, SensorRig, SynthConfig, World, generate_segment, simulate_frame};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::OnceLock;

const SCALE: f64 = 0.25;
const FRAMES: usize = 2;
const SEED: u64 = 7;

struct Fixture {
    _dir: tempfile::TempDir,
    tfrecord: PathBuf,
    truth: PathBuf,
    frames: Vec<RingFrame>,
    json: serde_json::Value,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let cfg = SynthConfig { frames: FRAMES, seed: SEED, scale: SCALE, ..SynthConfig::default() };
        let out = generate_segment(dir.path(), &cfg).unwrap();
        let frames = FrameReader::open(&out.tfrecord, ReaderOptions::default())
            .unwrap()
            .collect::<Result<Vec<_>, _>>()
            .unwrap();
        let truth = out.truth_dir.clone().unwrap();
        let json = serde_json::from_slice(&std::fs::read(truth.join("segment.json")).unwrap()).unwrap();
        Fixture { tfrecord: out.tfrecord, truth, frames, json, _dir: dir }
    })
}

fn cfg() -> SynthConfig {
    SynthConfig { frames: FRAMES, seed: SEED, scale: SCALE, ..SynthConfig::default() }
}

#[test]
fn labels_and_calibrations_round_trip() {
    let f = fixture();
    assert_eq!(f.frames.len(), FRAMES);
    let rig = SensorRig::waymo_sample(SCALE).unwrap();
    for (k, frame) in f.frames.iter().enumerate() {
        assert_eq!(frame.segment, ringaug_synth::segment_name(&cfg()));
        let truth = &f.json["frame_list"][k];
        assert_eq!(frame.timestamp_micros, truth["timestamp_micros"].as_i64().unwrap());
        let labels = truth["labels"].as_array().unwrap();
        assert!(labels.len() > 20, "only {} labels", labels.len());
        assert_eq!(frame.labels.len(), labels.len());
        for (l, t) in frame.labels.iter().zip(labels) {
            assert_eq!(l.id, t["id"].as_str().unwrap());
            assert_eq!(l.class.as_str(), t["class"].as_str().unwrap());
            let b =
                t["box_waymo"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect::<Vec<_>>();
            let got = [
                l.box3.center.x(),
                l.box3.center.y(),
                l.box3.center.z(),
                l.box3.length,
                l.box3.width,
                l.box3.height,
                l.box3.heading,
            ];
            for (a, e) in got.iter().zip(&b) {
                assert!((a - e).abs() < 1e-9, "{}: {got:?} vs {b:?}", l.id);
            }
            assert_eq!(
                l.num_lidar_points_in_box.unwrap() as u64,
                t["num_lidar_points_in_box"].as_u64().unwrap()
            );
        }
        // Cameras, keyed by name, exactly as the rig.
        for (name, cam) in &rig.cameras {
            let got = frame.camera(*name).unwrap();
            assert_eq!((got.model.width_px, got.model.height_px), (cam.width_px, cam.height_px));
            for (a, e) in got.model.intrinsics.to_waymo().iter().zip(cam.intrinsics.to_waymo()) {
                assert!((a - e).abs() < 1e-12);
            }
            let (a, e) =
                (got.model.vehicle_from_camera.to_row_major(), cam.vehicle_from_camera.to_row_major());
            assert!(a.iter().zip(e).all(|(a, e)| (a - e).abs() < 1e-12));
            let (w, h) = ringaug_decode::jpeg::dimensions(&got.jpeg).unwrap();
            assert_eq!((w, h), (cam.width_px, cam.height_px));
        }
        for l in &rig.lidars {
            let got = &frame.lidar_calibrations[&l.calibration.name];
            assert_eq!(got.beam_inclinations, l.calibration.beam_inclinations);
        }
    }
}

#[test]
fn lidar_points_equal_what_was_simulated_and_lie_on_surfaces() {
    let f = fixture();
    let world = World::generate(SEED, FRAMES as f64 / 10.0);
    let rig = SensorRig::waymo_sample(SCALE).unwrap();
    let sim = simulate_frame(&world, &rig, &cfg(), 0).unwrap();
    let frame = &f.frames[0];
    let points = point_cloud(frame).unwrap();
    let expected: usize = sim.lidars.iter().map(|l| l.truth.len()).sum();
    assert_eq!(points.len(), expected);
    let vehicle_from_world = sim.world_from_vehicle.inverse();
    let world_from_vehicle = sim.world_from_vehicle;
    let mut truth = BTreeMap::new();
    for l in &sim.lidars {
        for (ret, row, col, r) in &l.truth {
            truth.insert((l.name, *ret, *row, *col), *r);
        }
    }
    let scene = SceneGeometry::new(&world.statics, &sim.objects, world.seed);
    let mut worst = 0.0f64;
    let mut range_errors = Vec::new();
    let mut surface = Vec::new();
    for p in &points {
        let t = truth[&(p.laser, p.return_index, p.row, p.col)];
        let written = vehicle_from_world * Point3::<WorldFrame>::from_coords(t.point_world);
        worst = worst.max(p.position.distance(written));
        range_errors.push((f64::from(p.range) - t.true_range).abs());
        surface.push(scene.surface_distance((world_from_vehicle * p.position).coords));
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (mr, ms) = (median(range_errors), median(surface));
    eprintln!(
        "{} points; worst decode error {worst:.4} m; median |range − true range| {mr:.4} m; median surface distance {ms:.4} m",
        points.len()
    );
    assert!(worst < 5e-3, "decoded points differ from what was written by up to {worst} m");
    assert!(mr < 0.01, "median range error {mr}");
    assert!(ms < 0.01, "median surface distance {ms}");
    // Every LiDAR contributed, TOP the most.
    let mut per: BTreeMap<_, usize> = BTreeMap::new();
    for p in &points {
        *per.entry(p.laser).or_default() += 1;
    }
    assert_eq!(per.len(), 5);
    assert!(per[&ringaug_decode::LaserName::Top] > 50_000, "{per:?}");
}

fn cross(o: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
}

fn convex_hull(mut p: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    p.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let mut lower: Vec<(f64, f64)> = Vec::new();
    for &q in &p {
        while lower.len() >= 2 && cross(lower[lower.len() - 2], lower[lower.len() - 1], q) <= 0.0 {
            lower.pop();
        }
        lower.push(q);
    }
    let mut upper: Vec<(f64, f64)> = Vec::new();
    for &q in p.iter().rev() {
        while upper.len() >= 2 && cross(upper[upper.len() - 2], upper[upper.len() - 1], q) <= 0.0 {
            upper.pop();
        }
        upper.push(q);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

fn inside(hull: &[(f64, f64)], q: (f64, f64)) -> bool {
    (0..hull.len()).all(|i| cross(hull[i], hull[(i + 1) % hull.len()], q) >= -1e-9)
}

#[test]
fn projected_labels_enclose_the_true_masks() {
    let f = fixture();
    let frame = &f.frames[0];
    let labels = f.json["frame_list"][0]["labels"].as_array().unwrap();
    let instance_of: BTreeMap<String, u16> = labels
        .iter()
        .map(|l| (l["id"].as_str().unwrap().to_string(), l["instance"].as_u64().unwrap() as u16))
        .collect();
    let mut checked = 0;
    for name in CameraName::ALL {
        let cam = frame.camera(name).unwrap();
        let mask =
            image::open(f.truth.join(format!("frame_0000/{name}_instance.png"))).unwrap().into_luma16();
        let mut pixels: BTreeMap<u16, Vec<(f64, f64)>> = BTreeMap::new();
        for (x, y, v) in mask.enumerate_pixels() {
            if v[0] > 0 {
                pixels.entry(v[0]).or_default().push((f64::from(x) + 0.5, f64::from(y) + 0.5));
            }
        }
        let camera_from_vehicle = cam.model.camera_from_vehicle();
        for l in &frame.labels {
            let Some(px) = pixels.get(&instance_of[&l.id]) else { continue };
            if px.len() < 20 {
                continue;
            }
            let corners = l.box3.corners();
            if corners.iter().any(|c| (camera_from_vehicle * *c).x() < 0.3) {
                continue;
            }
            let mut outline = Vec::new();
            for &(a, b) in ringaug_geometry::Box3::<ringaug_geometry::Vehicle>::edges() {
                for i in 0..=16 {
                    let p = corners[a] + (corners[b] - corners[a]) * (f64::from(i) / 16.0);
                    if let Projection::Pixel(q) = cam.model.project_camera_point(camera_from_vehicle * p) {
                        outline.push((q.u, q.v));
                    }
                }
            }
            let hull = convex_hull(outline);
            let enclosed = px.iter().filter(|q| inside(&hull, **q)).count();
            let share = enclosed as f64 / px.len() as f64;
            assert!(
                share >= 0.99,
                "{name} {}: only {:.2}% of {} mask pixels inside the projected box",
                l.id,
                share * 100.0,
                px.len()
            );
            checked += 1;
        }
    }
    assert!(checked > 20, "only {checked} objects checked");
}

#[test]
fn same_seed_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let cfg =
        |seed| SynthConfig { frames: 1, seed, scale: 0.1, write_truth: false, ..SynthConfig::default() };
    let a = std::fs::read(generate_segment(&dir.path().join("a"), &cfg(3)).unwrap().tfrecord).unwrap();
    let b = std::fs::read(generate_segment(&dir.path().join("b"), &cfg(3)).unwrap().tfrecord).unwrap();
    let c = std::fs::read(generate_segment(&dir.path().join("c"), &cfg(4)).unwrap().tfrecord).unwrap();
    assert!(a == b, "same seed gave different bytes");
    assert!(a != c, "different seeds gave the same bytes");
    let _ = &fixture().tfrecord;
}

#[test]
fn truth_files_follow_the_documented_layout() {
    let f = fixture();
    let dir = f.truth.join("frame_0001");
    for name in CameraName::ALL {
        for suffix in
            ["depth", "instance", "rect_rgb", "rect_depth", "rect_instance", "empty_rgb", "empty_depth"]
        {
            assert!(dir.join(format!("{name}_{suffix}.png")).exists(), "{name}_{suffix}.png");
        }
    }
    let bev = image::open(dir.join("bev_occupancy.png")).unwrap().into_luma8();
    assert_eq!(bev.dimensions(), (256, 256));
    let values: std::collections::BTreeSet<u8> = bev.pixels().map(|p| p[0]).collect();
    assert_eq!(values.into_iter().collect::<Vec<_>>(), vec![0, 1, 2]);
    // The ego's own cell, just ahead of the origin, is free road.
    assert_eq!(bev.get_pixel(128, 120)[0], 0);
}
