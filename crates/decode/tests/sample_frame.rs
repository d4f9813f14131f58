//! Decoding the real Waymo frame, checked against Waymo's own numbers in it.
#![allow(clippy::unwrap_used, missing_docs)]

mod common;

use ringaug_decode::{CameraName, FrameReader, ObjectClass, ReaderOptions, jpeg};
use ringaug_geometry::{Box3, Projection, Vehicle};

fn frame() -> ringaug_decode::RingFrame {
    let frames: Vec<_> = FrameReader::open(&common::sample_path(), ReaderOptions::default())
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(frames.len(), 1);
    frames.into_iter().next().unwrap()
}

#[test]
fn sample_has_the_documented_content() {
    let f = frame();
    assert_eq!(f.segment, "1024360143612057520_3580_000_3600_000");
    assert_eq!(f.timestamp_micros, 1_553_735_853_462_203);
    assert_eq!(f.labels.len(), 75);
    let sizes: Vec<_> = CameraName::ALL
        .iter()
        .map(|n| {
            let c = f.camera(*n).unwrap();
            (c.model.width_px, c.model.height_px)
        })
        .collect();
    assert_eq!(sizes, vec![(1920, 1280), (1920, 1280), (1920, 1280), (1920, 886), (1920, 886)]);
    // Images are keyed by name although the file stores them as [1, 2, 4, 3, 5].
    for (name, cam) in &f.cameras {
        assert_eq!(cam.name, *name);
        let (w, h) = jpeg::dimensions(&cam.jpeg).unwrap();
        assert_eq!((w, h), (cam.model.width_px, cam.model.height_px), "{name}");
        assert!(cam.panoptic.is_some());
    }
    // The sample's LiDAR entries are empty: no scans, but five calibrations, TOP with 64 beams.
    assert!(f.lidar_scans.is_empty());
    assert_eq!(f.lidar_calibrations.len(), 5);
    let top = &f.lidar_calibrations[&ringaug_decode::LaserName::Top];
    assert_eq!(top.beam_inclinations.len(), 64);
    assert!(top.beam_inclinations.windows(2).all(|w| w[0] < w[1]));
    assert!((top.vehicle_from_sensor.translation().z - 2.18).abs() < 0.01);
    let total: usize =
        [ObjectClass::Vehicle, ObjectClass::Pedestrian, ObjectClass::Cyclist, ObjectClass::Sign]
            .iter()
            .map(|c| f.count_class(*c))
            .sum();
    assert_eq!(total, 75);
    assert_eq!(f.conditions.location.as_deref(), Some("location_sf"));
    assert_eq!(f.projected_labels.values().map(Vec::len).sum::<usize>(), 62);
}

#[test]
fn jpeg_full_and_reduced_agree() {
    let f = frame();
    let cam = f.camera(CameraName::Front).unwrap();
    let full = jpeg::decode(&cam.jpeg).unwrap();
    assert_eq!(full.dimensions(), (1920, 1280));
    let quarter = jpeg::decode_reduced(&cam.jpeg, 480, 320).unwrap();
    assert_eq!(quarter.dimensions(), (480, 320));
    // The DCT-scaled image matches a 4×4 box average of the full decode closely.
    let mut err = 0.0;
    for (x, y, p) in quarter.enumerate_pixels() {
        for c in 0..3 {
            let mut s = 0.0;
            for dy in 0..4 {
                for dx in 0..4 {
                    s += f64::from(full.get_pixel(x * 4 + dx, y * 4 + dy)[c]);
                }
            }
            err += (s / 16.0 - f64::from(p[c])).abs();
        }
    }
    let mean = err / (480.0 * 320.0 * 3.0);
    assert!(mean < 4.0, "mean abs difference {mean}");
}

/// Project a box's corners (through the distortion model) and take the clamped rectangle, as
/// Waymo builds `projected_lidar_labels`. Returns the centre. A corner in front of the camera
/// but outside the distortion model's range (far off axis, beyond the image) goes through the
/// plain pinhole instead, so that the clamped rectangle reaches the image border on its side,
/// as Waymo's does.
fn projected_centre(
    cam: &ringaug_decode::CameraView,
    camera_from_vehicle: &ringaug_geometry::Rigid3<ringaug_geometry::WaymoCamera, Vehicle>,
    b: &Box3,
) -> Option<(f64, f64)> {
    let (w, h) = (f64::from(cam.model.width_px), f64::from(cam.model.height_px));
    let i = &cam.model.intrinsics;
    let pts: Vec<_> = b
        .corners()
        .iter()
        .filter_map(|c| {
            let q = *camera_from_vehicle * *c;
            match cam.model.project_camera_point(q) {
                Projection::Pixel(p) => Some(p),
                Projection::OutsideDistortionRange => Some(ringaug_geometry::Pixel::new(
                    i.f_u_px * (-q.y() / q.x()) + i.c_u_px,
                    i.f_v_px * (-q.z() / q.x()) + i.c_v_px,
                )),
                Projection::Behind => None,
            }
        })
        .collect();
    if pts.is_empty() {
        return None;
    }
    let (mut u0, mut v0, mut u1, mut v1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in &pts {
        (u0, v0, u1, v1) = (u0.min(p.u), v0.min(p.v), u1.max(p.u), v1.max(p.v));
    }
    let (u0, u1, v0, v1) = (u0.clamp(0.0, w), u1.clamp(0.0, w), v0.clamp(0.0, h), v1.clamp(0.0, h));
    Some(((u0 + u1) / 2.0, (v0 + v1) / 2.0))
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn projected_labels_are_reproduced() {
    let f = frame();
    let mut all = Vec::new();
    for name in CameraName::ALL {
        let cam = f.camera(name).unwrap();
        let with_pose = cam.camera_from_frame_vehicle(&f.global_from_vehicle);
        let calibration_only = cam.model.camera_from_vehicle();
        let mut errors_b = Vec::new();
        let mut errors_a = Vec::new();
        for p in &f.projected_labels[&name] {
            let laser_id = p.id.strip_suffix(&format!("_{name}")).unwrap();
            let label = f.labels.iter().find(|l| l.id == laser_id).unwrap();
            let (u, v) = projected_centre(cam, &with_pose, &label.box3).unwrap();
            errors_b.push((u - p.center_u).abs() + (v - p.center_v).abs());
            let (u, v) = projected_centre(cam, &calibration_only, &label.box3).unwrap();
            errors_a.push((u - p.center_u).abs() + (v - p.center_v).abs());
        }
        assert!(!errors_b.is_empty(), "{name}: no projected labels");
        let worst = errors_b.iter().copied().fold(0.0f64, f64::max);
        let beyond = errors_b.iter().filter(|e| **e > 2.0).count();
        let n = errors_b.len();
        all.extend(errors_b.iter().copied());
        let (mb, ma) = (median(errors_b), median(errors_a));
        eprintln!(
            "{name}: centre error over all {n} projected labels: median {mb:.3} px with the image pose ({ma:.3} px without), worst {worst:.2} px, {beyond} beyond 2 px"
        );
        assert!(mb < 0.5, "{name}: median centre error {mb} px");
        assert!(ma < 0.5, "{name}: median centre error {ma} px without image pose");
    }
    let worst = all.iter().copied().fold(0.0f64, f64::max);
    let beyond = all.iter().filter(|e| **e > 2.0).count();
    eprintln!("all {} labels: worst {worst:.2} px, {beyond} beyond 2 px", all.len());
    assert!(worst < 2.0, "worst centre error {worst} px");
}
