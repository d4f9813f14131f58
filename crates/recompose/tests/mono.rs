//! Rigs of fewer cameras than the database's ring: the paper's Waymo-Mono setting (FRONT alone)
//! and the three front cameras. A sample holds those cameras only, objects stand where one of
//! them sees the ground, and the labels enclose the pixels the cameras show, with the rig
//! perturbation on, as the five-camera ring's do.
#![allow(clippy::unwrap_used, missing_docs)]

mod common;

use common::fixture::database;
use ringaug_decode::CameraName;
use ringaug_decompose::masks::{in_hull, projected_hull};
use ringaug_geometry::{MovedVehicle, Point3};
use ringaug_recompose::{Database, RecomposeConfig, RecomposeError, Recomposer, SampleKey};

/// Over `keys` samples of a recomposer whose rig is `cameras`: the share of every object's
/// pixels (over every camera) inside its label's projected box, and inside its 2D box; the
/// pixels counted; those of (object, camera) pairs with a box corner behind the camera.
fn label_figures(cameras: &[CameraName], keys: u64) -> (f64, f64, usize, usize) {
    let cfg = RecomposeConfig { cameras: cameras.to_vec(), ..RecomposeConfig::default() };
    let r = Recomposer::new(Database::open(&database()).unwrap(), cfg).unwrap();
    let (mut in_box, mut in_2d, mut total, mut inserted, mut behind) =
        (0usize, 0usize, 0usize, 0usize, 0usize);
    for i in 0..keys {
        let s = r.sample(SampleKey::new(3, 0, i % r.len() as u64)).unwrap();
        let names: Vec<CameraName> = s.cameras.iter().map(|c| c.name).collect();
        assert_eq!(names, cameras, "sample {i}: its cameras");
        for o in &s.objects {
            assert!(o.per_camera.iter().all(|(n, _)| cameras.contains(n)), "sample {i}: {:?}", o.per_camera);
        }
        for (k, o) in s.objects.iter().enumerate() {
            if o.inserted {
                inserted += 1;
                // Placed where one of the rig's cameras sees the ground under it: the box's
                // bottom centre, lifted by the rig motion's frame change, projects into one.
                let bottom = Point3::<MovedVehicle>::new(
                    o.box3.center.x(),
                    o.box3.center.y(),
                    o.box3.center.z() - o.box3.height / 2.0,
                );
                let nominal = s.motion.vehicle_from_moved() * bottom;
                let seen =
                    s.cameras.iter().any(|c| c.cam.project(nominal).is_some_and(|p| c.cam.contains(p)));
                assert!(seen, "sample {i} object {k}: placed where no camera of the rig sees");
            }
            for c in &s.cameras {
                let w = c.cam.width_px as usize;
                let px: Vec<usize> = (0..c.ids.len()).filter(|j| usize::from(c.ids[*j]) == k + 1).collect();
                if px.is_empty() {
                    continue;
                }
                // A box with a corner behind the camera has no projected hull: left out (and
                // counted), as the rig tests do.
                let Some(hull) = projected_hull(&c.cam, &o.box3) else {
                    behind += px.len();
                    continue;
                };
                total += px.len();
                in_box += px
                    .iter()
                    .filter(|j| in_hull(&hull, (*j % w) as f64 + 0.5, (*j / w) as f64 + 0.5))
                    .count();
                let b = o.per_camera.iter().find(|(n, _)| *n == c.name).map(|(_, v)| v.bbox2d).unwrap();
                in_2d += px
                    .iter()
                    .filter(|j| {
                        let (x, y) = ((*j % w) as u32, (*j / w) as u32);
                        x >= b[0] && y >= b[1] && x < b[2] && y < b[3]
                    })
                    .count();
            }
        }
    }
    assert!(inserted > 0, "{cameras:?}: nothing inserted");
    (in_box as f64 / total.max(1) as f64, in_2d as f64 / total.max(1) as f64, total, behind)
}

#[test]
fn rigs_of_one_or_three_cameras_label_what_they_show_as_the_ring_does() {
    let front = [CameraName::Front];
    let three = [CameraName::Front, CameraName::FrontLeft, CameraName::FrontRight];
    for (what, cams) in
        [("FRONT", &front[..]), ("three front cameras", &three[..]), ("the ring", &CameraName::ALL[..])]
    {
        let (boxed, framed, px, behind) = label_figures(cams, 12);
        eprintln!(
            "{what}: {:.2} % of {px} object pixels inside their labels' projected boxes ({behind} more of pairs with a box corner behind the camera left out), {:.2} % inside their 2D boxes",
            100.0 * boxed,
            100.0 * framed
        );
        assert!(boxed >= 0.99, "{what}: labels enclose {boxed}");
        assert!(framed >= 0.999, "{what}: 2D boxes enclose {framed}");
    }
}

/// A copy of the test database whose first segment's scene index has `from` replaced by `to`;
/// and that segment's name.
fn database_with_scene_index_edit(from: &str, to: &str) -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().unwrap();
    common::fixture::copy_db(&database(), dir.path());
    let seg = Database::open(dir.path()).unwrap().segments()[0].name.clone();
    let path = dir.path().join("scenes").join(format!("{seg}.json"));
    let text = std::fs::read_to_string(&path).unwrap().replace(from, to);
    std::fs::write(&path, text).unwrap();
    (dir, seg)
}

#[test]
fn a_camera_the_database_lacks_or_none_is_refused() {
    let none = RecomposeConfig { cameras: Vec::new(), ..RecomposeConfig::default() };
    let e = Recomposer::new(Database::open(&database()).unwrap(), none).err().unwrap().to_string();
    assert!(e.contains("recompose.cameras"), "{e}");
    let twice =
        RecomposeConfig { cameras: vec![CameraName::Front, CameraName::Front], ..RecomposeConfig::default() };
    assert!(Recomposer::new(Database::open(&database()).unwrap(), twice).is_err());
    // A database frame without the camera asked for: its index names the frame and the camera.
    let (dir, seg) = database_with_scene_index_edit("\"SIDE_LEFT\"", "\"SIDE_LEFT_GONE\"");
    let cfg = RecomposeConfig { cameras: vec![CameraName::SideLeft], ..RecomposeConfig::default() };
    let r = Recomposer::new(Database::open(dir.path()).unwrap(), cfg).unwrap();
    match r.sample(SampleKey::new(0, 0, 0)) {
        Err(e @ RecomposeError::MissingCamera { .. }) => {
            let m = e.to_string();
            assert!(m.contains("no camera SIDE_LEFT") && m.contains(&seg), "{m}");
        }
        other => panic!("expected a missing camera, got {other:?}"),
    }
}

#[test]
fn a_database_frame_holding_a_camera_twice_is_refused_by_name() {
    let (dir, seg) = database_with_scene_index_edit("\"FRONT_LEFT\"", "\"FRONT\"");
    let db = Database::open(dir.path()).unwrap();
    for e in [db.load_scene(0, false).err(), db.rig(0, None).err()] {
        match e {
            Some(e @ RecomposeError::Rig { .. }) => {
                let m = e.to_string();
                assert!(
                    m.contains("camera FRONT is in the rig twice") && m.contains(&format!("{seg}.json")),
                    "{m}"
                );
            }
            other => panic!("expected a camera twice, got {other:?}"),
        }
    }
}
