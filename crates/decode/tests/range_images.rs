//! Range images for all five LiDARs, built from known geometry, encoded as Waymo does
//! (MatrixFloat / MatrixInt32, zlib), written as a TFRecord, and decoded back to the same
//! vehicle-frame points within 1 mm.
#![allow(clippy::unwrap_used, clippy::type_complexity, clippy::needless_range_loop, missing_docs)]

mod common;

use glam::{DMat3, DVec3, EulerRot};
use prost::Message;
use ringaug_decode::lidar::{Matrix, compress_matrix_float, compress_matrix_i32};
use ringaug_decode::{FrameReader, LaserName, ReaderOptions, RecordWriter, point_cloud, proto};
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// A rectangular room (walls at x = ±30, y = ±20) on a flat floor z = 0, in the frame's vehicle
/// frame; returns the ray parameter of the first hit.
fn raycast(origin: DVec3, dir: DVec3) -> Option<f64> {
    let planes = [(0, 30.0), (0, -30.0), (1, 20.0), (1, -20.0), (2, 0.0)];
    planes
        .iter()
        .filter_map(|&(axis, value)| {
            let d = dir[axis];
            if d.abs() < 1e-12 {
                return None;
            }
            let t = (value - origin[axis]) / d;
            (t > 0.1).then_some(t)
        })
        .min_by(f64::total_cmp)
}

struct Rig {
    /// Row-major 4×4 of each LiDAR's extrinsic, with its inclinations as the calibration says.
    cal: proto::LaserCalibration,
    name: LaserName,
}

fn mat4(rot: DMat3, t: DVec3) -> [[f64; 4]; 4] {
    [
        [rot.x_axis.x, rot.y_axis.x, rot.z_axis.x, t.x],
        [rot.x_axis.y, rot.y_axis.y, rot.z_axis.y, t.y],
        [rot.x_axis.z, rot.y_axis.z, rot.z_axis.z, t.z],
        [0.0, 0.0, 0.0, 1.0],
    ]
}

fn from_row_major(m: &[f64]) -> (DMat3, DVec3) {
    let rot = DMat3::from_cols(
        DVec3::new(m[0], m[4], m[8]),
        DVec3::new(m[1], m[5], m[9]),
        DVec3::new(m[2], m[6], m[10]),
    );
    (rot, DVec3::new(m[3], m[7], m[11]))
}

#[test]
fn range_images_round_trip_to_vehicle_points() {
    // Real calibrations of the sample frame (extrinsics, TOP's 64 non-uniform beams).
    let sample = proto::Frame::decode(
        ringaug_decode::tfrecord::open(&common::sample_path(), ReaderOptions::default())
            .unwrap()
            .next()
            .unwrap()
            .unwrap()
            .data
            .as_slice(),
    )
    .unwrap();
    let context = sample.context.clone().unwrap();
    let rigs: Vec<Rig> = context
        .laser_calibrations
        .iter()
        .map(|c| Rig { cal: c.clone(), name: LaserName::from_proto(c.name.unwrap()).unwrap() })
        .collect();

    // Frame pose: far from the origin of the global frame, yawed.
    let frame_rot = DMat3::from_rotation_z(0.7);
    let frame_t = DVec3::new(-25211.3, 42391.8, -161.2);

    let mut lasers = Vec::new();
    let mut expected: BTreeMap<(LaserName, u8, u16, u16), (DVec3, f32, f32, bool, i32)> = BTreeMap::new();
    for rig in &rigs {
        let (h, w) = if rig.name == LaserName::Top { (64usize, 2650usize) } else { (200, 600) };
        let max_range = if rig.name == LaserName::Top { 75.0 } else { 20.0 };
        let (e_rot, e_t) = from_row_major(&rig.cal.extrinsic.as_ref().unwrap().transform);
        // Row inclinations: row 0 is the highest beam.
        let incl: Vec<f64> = if rig.cal.beam_inclinations.is_empty() {
            let (lo, hi) = (rig.cal.beam_inclination_min.unwrap(), rig.cal.beam_inclination_max.unwrap());
            (0..h).rev().map(|i| lo + (i as f64 + 0.5) * (hi - lo) / h as f64).collect()
        } else {
            rig.cal.beam_inclinations.iter().rev().copied().collect()
        };
        let az_corr = e_rot.x_axis.y.atan2(e_rot.x_axis.x);
        let mut ri = vec![0f32; h * w * 4];
        let mut ri2 = vec![0f32; h * w * 4];
        let mut pose = vec![0f32; h * w * 6];
        let mut cp = vec![0i32; h * w * 6];
        for row in 0..h {
            for col in 0..w {
                let az = ((w - col) as f64 - 0.5) / w as f64 * 2.0 * PI - PI - az_corr;
                let dir_s =
                    DVec3::new(incl[row].cos() * az.cos(), incl[row].cos() * az.sin(), incl[row].sin());
                // The vehicle at the time this pixel fired: 1.5 m further and 0.02 rad more yaw at
                // the end of the sweep (TOP only; the others are already in the frame's vehicle frame).
                let (to_frame_rot, to_frame_t, pose_values) = if rig.name == LaserName::Top {
                    let s = col as f64 / w as f64;
                    let pix_rot =
                        frame_rot * DMat3::from_euler(EulerRot::ZYX, 0.02 * s, 0.003 * s, -0.002 * s);
                    let pix_t = frame_t + frame_rot * DVec3::new(1.5 * s, 0.1 * s, 0.01 * s);
                    let (yaw, pitch, roll) = pix_rot.to_euler(EulerRot::ZYX);
                    let stored = [roll, pitch, yaw, pix_t.x, pix_t.y, pix_t.z].map(|v| v as f32);
                    // The decoder sees the f32 values; the truth is what they describe.
                    let [r, p, y, x, yy, z] = stored.map(f64::from);
                    let rot = DMat3::from_euler(EulerRot::ZYX, y, p, r);
                    let t = DVec3::new(x, yy, z);
                    (frame_rot.transpose() * rot, frame_rot.transpose() * (t - frame_t), Some(stored))
                } else {
                    (DMat3::IDENTITY, DVec3::ZERO, None)
                };
                let origin = to_frame_rot * e_t + to_frame_t;
                let dir = to_frame_rot * (e_rot * dir_s);
                let i = row * w + col;
                if let Some(p) = pose_values {
                    pose[i * 6..i * 6 + 6].copy_from_slice(&p);
                }
                let Some(t) = raycast(origin, dir).filter(|t| *t < max_range) else { continue };
                let (intensity, elongation, nlz) =
                    ((row % 7) as f32 * 0.1, (col % 5) as f32 * 0.2, col % 13 == 0);
                ri[i * 4..i * 4 + 4].copy_from_slice(&[
                    t as f32,
                    intensity,
                    elongation,
                    if nlz { 1.0 } else { 0.0 },
                ]);
                let cam = ((row + col) % 6) as i32;
                cp[i * 6..i * 6 + 3].copy_from_slice(&[cam, col as i32, row as i32]);
                let key = (rig.name, 0, row as u16, col as u16);
                expected.insert(key, (origin + dir * f64::from(t as f32), intensity, elongation, nlz, cam));
                // A weaker second return 2.5 m short of the first, on every 3rd column.
                if col % 3 == 0 && t > 3.0 {
                    let t2 = (t - 2.5) as f32;
                    ri2[i * 4..i * 4 + 4].copy_from_slice(&[t2, 0.05, 0.5, 0.0]);
                    expected.insert(
                        (rig.name, 1, row as u16, col as u16),
                        (origin + dir * f64::from(t2), 0.05, 0.5, false, 0),
                    );
                }
            }
        }
        let m = |data: Vec<f32>, c: usize| Matrix { dims: vec![h, w, c], data };
        lasers.push(proto::Laser {
            name: Some(rig.name.to_proto()),
            ri_return1: Some(proto::RangeImage {
                range_image_compressed: Some(compress_matrix_float(&m(ri, 4))),
                camera_projection_compressed: Some(compress_matrix_i32(&Matrix {
                    dims: vec![h, w, 6],
                    data: cp,
                })),
                range_image_pose_compressed: (rig.name == LaserName::Top)
                    .then(|| compress_matrix_float(&m(pose, 6))),
                ..Default::default()
            }),
            ri_return2: Some(proto::RangeImage {
                range_image_compressed: Some(compress_matrix_float(&m(ri2, 4))),
                ..Default::default()
            }),
        });
    }
    let frame_pose: Vec<f64> = mat4(frame_rot, frame_t).iter().flatten().copied().collect();
    let frame = proto::Frame {
        context: Some(context),
        timestamp_micros: Some(1),
        pose: Some(proto::Transform { transform: frame_pose }),
        lasers,
        ..Default::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lidar.tfrecord");
    let mut w = RecordWriter::new(std::fs::File::create(&path).unwrap());
    w.write(&frame.encode_to_vec()).unwrap();
    w.into_inner().unwrap();

    let decoded = FrameReader::open(&path, ReaderOptions::default()).unwrap().next().unwrap().unwrap();
    let points = point_cloud(&decoded).unwrap();
    assert_eq!(points.len(), expected.len());
    let mut worst = 0.0f64;
    let mut per_laser: BTreeMap<LaserName, usize> = BTreeMap::new();
    for p in &points {
        let (pos, intensity, elongation, nlz, cam) = expected[&(p.laser, p.return_index, p.row, p.col)];
        worst = worst.max((p.position.coords - pos).length());
        assert_eq!((p.intensity, p.elongation, p.in_no_label_zone), (intensity, elongation, nlz));
        if p.return_index == 0 {
            let proj = p.camera_projections[0];
            assert_eq!(proj.map(|c| c.camera.to_proto()).unwrap_or(0), cam);
            if let Some(c) = proj {
                assert_eq!((c.x, c.y), (i32::from(p.col), i32::from(p.row)));
            }
        }
        *per_laser.entry(p.laser).or_default() += 1;
        // Every point lies on the room's surfaces.
        let c = p.position.coords;
        let on_surface = [c.x.abs() - 30.0, c.y.abs() - 20.0, c.z].iter().any(|d| d.abs() < 1e-3);
        assert!(on_surface || p.return_index == 1, "{c:?} is on no surface");
    }
    assert_eq!(per_laser.len(), 5, "{per_laser:?}");
    assert!(per_laser[&LaserName::Top] > 100_000, "{per_laser:?}");
    assert!(worst < 1e-3, "worst point error {worst} m");
}
