//! Property tests for the geometry crate's round trips and invariants.
#![allow(clippy::unwrap_used, missing_docs)]

use proptest::prelude::*;
use ringaug_geometry::*;
use std::f64::consts::PI;

fn rotation(roll: f64, pitch: f64, yaw: f64) -> DMat3 {
    DMat3::from_rotation_z(yaw) * DMat3::from_rotation_y(pitch) * DMat3::from_rotation_x(roll)
}

fn any_rigid() -> impl Strategy<Value = Rigid3<Vehicle, WaymoCamera>> {
    (-PI..PI, -1.5..1.5, -PI..PI, -50.0..50.0, -50.0..50.0, -5.0..5.0f64)
        .prop_map(|(r, p, y, tx, ty, tz)| Rigid3::from_parts(rotation(r, p, y), DVec3::new(tx, ty, tz)))
}

fn any_box() -> impl Strategy<Value = Box3> {
    (-60.0..60.0, -60.0..60.0, -2.0..3.0, 0.2..12.0, 0.2..4.0, 0.3..4.0, -PI..PI).prop_map(
        |(x, y, z, l, w, h, heading)| Box3 {
            center: Point3::new(x, y, z),
            length: l,
            width: w,
            height: h,
            heading,
        },
    )
}

/// Waymo-like FRONT camera intrinsics (k2 ≈ −0.32).
const FRONT: [f64; 9] = [
    2_055.556_149_361_639_5,
    2_055.556_149_361_639_5,
    939.657_469_193_818_4,
    641.072_182_860_873_4,
    0.032_316_008_498_791_46,
    -0.321_412_482_926_665_45,
    0.000_793_258_395_371_263_5,
    -0.000_625_749_354_133_973_1,
    0.0,
];

proptest! {
    #[test]
    fn inverse_undoes_transform(t in any_rigid(), x in -100.0..100.0, y in -100.0..100.0, z in -10.0..10.0f64) {
        let p = Point3::<WaymoCamera>::new(x, y, z);
        let back = t.inverse() * (t * p);
        prop_assert!(back.distance(p) < 1e-9);
        let id = t.inverse() * t;
        prop_assert!((id.rotation() - DMat3::IDENTITY).to_cols_array().iter().all(|v| v.abs() < 1e-12));
        prop_assert!(id.translation().length() < 1e-9);
    }

    #[test]
    fn vectors_ignore_translation(t in any_rigid(), x in -1.0..1.0, y in -1.0..1.0, z in -1.0..1.0f64) {
        let a = Point3::<WaymoCamera>::new(x, y, z);
        let b = Point3::<WaymoCamera>::new(2.0 * x, -y, z + 1.0);
        let moved = (t * b) - (t * a);
        prop_assert!((moved.coords - (t * (b - a)).coords).length() < 1e-9);
        prop_assert!(((b - a).norm() - moved.norm()).abs() < 1e-9);
    }

    #[test]
    fn row_major_round_trip(t in any_rigid()) {
        let back = Rigid3::<Vehicle, WaymoCamera>::try_from_row_major(&t.to_row_major()).unwrap();
        prop_assert!((back.rotation() - t.rotation()).to_cols_array().iter().all(|v| v.abs() < 1e-12));
        prop_assert!((back.translation() - t.translation()).length() < 1e-12);
    }

    #[test]
    fn distortion_round_trip(u in -0.45..0.45, v in -0.3..0.3f64) {
        let intr = DistortionIntrinsics::from_waymo(&FRONT).unwrap();
        if let Some((ud, vd)) = intr.distort(u, v) {
            let (u2, v2) = intr.undistort(ud, vd);
            prop_assert!((u2 - u).abs() < 1e-9 && (v2 - v).abs() < 1e-9, "{u},{v} -> {u2},{v2}");
        }
    }

    #[test]
    fn project_unproject_round_trip(t in any_rigid(), u in 10.0..1910.0, v in 10.0..1270.0, depth in 0.5..80.0f64) {
        let cam = WaymoCameraModel::new(&FRONT, t, 1920, 1280).unwrap();
        let p_cam = cam.unproject(Pixel::new(u, v), depth);
        prop_assert!((p_cam.x() - depth).abs() < 1e-12);
        let p_vehicle = cam.vehicle_from_camera * p_cam;
        let px = cam.project(p_vehicle).unwrap();
        prop_assert!((px.u - u).abs() < 1e-6 && (px.v - v).abs() < 1e-6);
    }

    #[test]
    fn pinhole_round_trip(t in any_rigid(), u in 0.0..800.0, v in 0.0..352.0, depth in 0.5..80.0f64) {
        let cam = PinholeCamera::from_waymo(&WaymoCameraModel::new(&FRONT, t, 1920, 1280).unwrap())
            .resized_cropped(800.0 / 1920.0, 0.0, 180.0, 800, 352);
        let p = cam.vehicle_from_camera * cam.unproject(Pixel::new(u, v), depth);
        let px = cam.project(p).unwrap();
        prop_assert!((px.u - u).abs() < 1e-6 && (px.v - v).abs() < 1e-6);
    }

    #[test]
    fn mmdet_round_trip(b in any_box()) {
        let m = MmdetBox::from(&b);
        prop_assert!((m.z_bottom - (b.center.z() - b.height / 2.0)).abs() < 1e-12);
        let back = Box3::from(&m);
        prop_assert!(back.center.distance(b.center) < 1e-12);
        prop_assert!((normalize_angle(back.heading - b.heading)).abs() < 1e-12);
    }

    #[test]
    fn nuscenes_round_trip(b in any_box()) {
        let n = NuScenesBox::from(&b);
        let q = n.rotation;
        prop_assert!(((q[0] * q[0] + q[3] * q[3]) - 1.0).abs() < 1e-12);
        prop_assert_eq!(n.size, [b.width, b.length, b.height]);
        let back = Box3::from(&n);
        prop_assert!((back.length - b.length).abs() < 1e-12 && (back.width - b.width).abs() < 1e-12);
        prop_assert!(normalize_angle(back.heading - b.heading).abs() < 1e-9);
    }

    #[test]
    fn corners_are_inside_and_iou_is_symmetric(a in any_box(), b in any_box()) {
        for c in a.corners() {
            prop_assert!(a.contains(Point3::from_coords(c.coords + (a.center - c).coords * 1e-9)));
        }
        prop_assert!((a.bev_iou(&a) - 1.0).abs() < 1e-9);
        let (ab, ba) = (a.bev_iou(&b), b.bev_iou(&a));
        prop_assert!((ab - ba).abs() < 1e-9 && (0.0..=1.0 + 1e-12).contains(&ab));
        prop_assert!(a.iou_3d(&b) <= ab + 1e-9);
    }

    #[test]
    fn heading_is_normalized(a in -100.0..100.0f64) {
        let n = normalize_angle(a);
        prop_assert!((-PI..PI).contains(&n));
        prop_assert!(((a - n) / (2.0 * PI)).fract().abs() < 1e-9 || ((a - n) / (2.0 * PI)).fract().abs() > 1.0 - 1e-9);
    }
}

#[test]
fn bev_iou_of_known_overlaps() {
    let unit = |x: f64, y: f64, heading: f64| Box3::<Vehicle> {
        center: Point3::new(x, y, 0.0),
        length: 2.0,
        width: 2.0,
        height: 1.0,
        heading,
    };
    // Half-shifted squares: intersection 2, union 6.
    assert!((unit(0.0, 0.0, 0.0).bev_iou(&unit(1.0, 0.0, 0.0)) - 1.0 / 3.0).abs() < 1e-12);
    // A square rotated by 90° is itself.
    assert!((unit(0.0, 0.0, 0.0).bev_iou(&unit(0.0, 0.0, PI / 2.0)) - 1.0).abs() < 1e-12);
    // Rotated by 45°: intersection is a regular octagon of area 8(√2 − 1).
    let octagon = 8.0 * (2f64.sqrt() - 1.0);
    let iou = octagon / (8.0 - octagon);
    assert!((unit(0.0, 0.0, 0.0).bev_iou(&unit(0.0, 0.0, PI / 4.0)) - iou).abs() < 1e-12);
    assert_eq!(unit(0.0, 0.0, 0.0).bev_iou(&unit(5.0, 0.0, 0.3)), 0.0);
    // 3D: same footprint, half the height overlapping: 1 / 3.
    let mut up = unit(0.0, 0.0, 0.0);
    up.center = Point3::new(0.0, 0.0, 0.5);
    assert!((unit(0.0, 0.0, 0.0).iou_3d(&up) - 1.0 / 3.0).abs() < 1e-12);
}

#[test]
fn camera_axes_are_waymo_and_opencv() {
    let cv_from_w = opencv_from_waymo_camera();
    // Waymo forward (x) is OpenCV forward (z); Waymo left (y) is OpenCV −x; Waymo up is OpenCV −y.
    assert!(((cv_from_w * Point3::<WaymoCamera>::new(1.0, 0.0, 0.0)).coords - DVec3::Z).length() < 1e-15);
    assert!(((cv_from_w * Point3::<WaymoCamera>::new(0.0, 1.0, 0.0)).coords + DVec3::X).length() < 1e-15);
    assert!(((cv_from_w * Point3::<WaymoCamera>::new(0.0, 0.0, 1.0)).coords + DVec3::Y).length() < 1e-15);
    // A point straight ahead of an identity-mounted camera lands on the principal point.
    let cam = WaymoCameraModel::new(&FRONT, Rigid3::identity(), 1920, 1280).unwrap();
    let px = cam.project(Point3::new(10.0, 0.0, 0.0)).unwrap();
    assert!((px.u - FRONT[2]).abs() < 1e-9 && (px.v - FRONT[3]).abs() < 1e-9);
    // A point to the left projects left of the centre, a point above projects above it.
    let left = cam.project(Point3::new(10.0, 1.0, 0.0)).unwrap();
    let up = cam.project(Point3::new(10.0, 0.0, 1.0)).unwrap();
    assert!(left.u < FRONT[2] && up.v < FRONT[3]);
    assert!(cam.project(Point3::new(-1.0, 0.0, 0.0)).is_none());
    // Far off axis the distortion guard rejects the point.
    assert!(cam.project(Point3::new(1.0, 3.0, 0.0)).is_none());
}

#[test]
fn bad_matrices_are_rejected() {
    let mut m = Rigid3::<Vehicle, WaymoCamera>::identity().to_row_major();
    m[0] = 2.0;
    assert!(matches!(
        Rigid3::<Vehicle, WaymoCamera>::try_from_row_major(&m),
        Err(TransformError::NotRotation { .. })
    ));
    assert_eq!(
        Rigid3::<Vehicle, WaymoCamera>::try_from_row_major(&m[..15]),
        Err(TransformError::WrongLength(15))
    );
    m[0] = f64::NAN;
    assert_eq!(Rigid3::<Vehicle, WaymoCamera>::try_from_row_major(&m), Err(TransformError::NonFinite));
}
