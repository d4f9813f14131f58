//! Rig perturbation, the geometry (docs/design.md#rig-perturbation): one rigid motion of the
//! whole five-camera rig per sample, drawn from the key, and what it does to cameras and labels.
//!
//! The rig moves as one body about the vehicle origin: `vehicle_from_moved = [R | t]` with
//! `R = Rz(yaw) · Ry(pitch) · Rx(roll)` (vehicle axes: x forward, y left, z up; a positive pitch
//! tips the forward axis down, a positive roll lowers the left side) and `t = (forward, lateral,
//! vertical)`. Camera j of the moved rig sits at `vehicle_from_moved · vehicle_from_camera_j`;
//! its image is re-rendered ([`crate::rewarp`]) but handed to the detector with the nominal
//! calibration, so the labels move into the moved rig's frame: `moved_from_vehicle · box`.

use crate::key::{SampleKey, Stream};
use rand::RngExt;
use ringaug_core::Rig;
use ringaug_geometry::{Box3, DMat3, DVec3, MovedVehicle, PinholeCamera, Rigid3, Vehicle};
use serde::{Deserialize, Serialize};

/// `[recompose.rig]` settings: the paper's ranges, each motion on with probability `p_on`.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RigConfig {
    /// Rig perturbation at all (`ringaug sample --no-rig` turns it off).
    pub enabled: bool,
    /// Each motion below is applied with this probability, independently (the paper: 0.5).
    pub p_on: f64,
    /// Pitch ~ U(−max, max) (deg).
    pub pitch_max_deg: f64,
    /// Roll ~ U(−max, max) (deg).
    pub roll_max_deg: f64,
    /// Forward shift ~ U(−max, max) (m).
    pub forward_max_m: f64,
    /// Yaw ~ U(−max, max) (deg); 0 = off (the paper does not perturb yaw).
    pub yaw_max_deg: f64,
    /// Lateral shift ~ U(−max, max) (m); 0 = off.
    pub lateral_max_m: f64,
    /// Vertical shift ~ U(−max, max) (m); 0 = off.
    pub vertical_max_m: f64,
    /// Frames before and after the sample's whose static scenes fill what the sample's own
    /// cameras did not see (0 = none).
    pub neighbour_frames: usize,
    /// Frames between the sample's and its neighbours (1 = adjacent).
    pub neighbour_stride: usize,
    /// The neighbours' cameras are sources at 1/this of the working resolution per axis (every
    /// n-th pixel of every n-th row; 1 = all pixels).
    pub neighbour_decimation: usize,
    /// Largest share of any camera's pixels the re-render may make up (fill); a motion beyond it
    /// is drawn again.
    pub max_unobserved: f64,
    /// Motions drawn at most per sample; when none meets `max_unobserved` the sample keeps the
    /// nominal rig.
    pub max_draws: usize,
}

impl Default for RigConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            p_on: 0.5,
            pitch_max_deg: 2.0,
            roll_max_deg: 2.0,
            forward_max_m: 2.0,
            yaw_max_deg: 0.0,
            lateral_max_m: 0.0,
            vertical_max_m: 0.0,
            neighbour_frames: 1,
            neighbour_stride: 2,
            neighbour_decimation: 2,
            max_unobserved: 0.10,
            max_draws: 4,
        }
    }
}

impl RigConfig {
    /// No perturbation.
    pub fn off() -> Self {
        Self { enabled: false, ..Self::default() }
    }

    /// Check every value; the error names the key.
    pub fn validate(&self) -> Result<(), (&'static str, &'static str)> {
        if !(0.0..=1.0).contains(&self.p_on) {
            return Err(("rig.p_on", "must be in [0, 1]"));
        }
        let angles = [("rig.pitch_max_deg", self.pitch_max_deg), ("rig.roll_max_deg", self.roll_max_deg)];
        for (k, v) in angles.into_iter().chain([("rig.yaw_max_deg", self.yaw_max_deg)]) {
            if !(0.0..=10.0).contains(&v) {
                return Err((k, "must be in [0, 10] deg"));
            }
        }
        let shifts = [
            ("rig.forward_max_m", self.forward_max_m),
            ("rig.lateral_max_m", self.lateral_max_m),
            ("rig.vertical_max_m", self.vertical_max_m),
        ];
        for (k, v) in shifts {
            if !(0.0..=5.0).contains(&v) {
                return Err((k, "must be in [0, 5] m"));
            }
        }
        if self.neighbour_frames > 8 {
            return Err(("rig.neighbour_frames", "must be in [0, 8]"));
        }
        if !(1..=4).contains(&self.neighbour_decimation) {
            return Err(("rig.neighbour_decimation", "must be in [1, 4]"));
        }
        if !(1..=20).contains(&self.neighbour_stride) {
            return Err(("rig.neighbour_stride", "must be in [1, 20]"));
        }
        if !(self.max_unobserved > 0.0 && self.max_unobserved <= 1.0) {
            return Err(("rig.max_unobserved", "must be in (0, 1]"));
        }
        if !(1..=16).contains(&self.max_draws) {
            return Err(("rig.max_draws", "must be in [1, 16]"));
        }
        Ok(())
    }
}

/// The rig perturbation of a sample (all zero when off).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct RigMotion {
    /// Pitch of the rig about the vehicle y axis (deg; positive tips the forward axis down).
    pub pitch_deg: f64,
    /// Roll of the rig about the vehicle x axis (deg; positive lowers the left side).
    pub roll_deg: f64,
    /// Forward shift of the rig along the vehicle x axis (m).
    pub forward_m: f64,
    /// Yaw of the rig about the vehicle z axis (deg).
    pub yaw_deg: f64,
    /// Shift along the vehicle y axis (m, left).
    pub lateral_m: f64,
    /// Shift along the vehicle z axis (m, up).
    pub vertical_m: f64,
}

impl RigMotion {
    /// The motion of sample `key`: the first of [`RigMotion::draws`].
    pub fn draw(key: &SampleKey, cfg: &RigConfig) -> Self {
        Self::draws(key, cfg).next().unwrap_or_default()
    }

    /// The motions of sample `key`, in the order they are tried: each component U(−max, max),
    /// on with probability `p_on`, from the key's rig stream (always six draws and six gates per
    /// motion, in a fixed order). Without rig perturbation, the identity once.
    pub fn draws(key: &SampleKey, cfg: &RigConfig) -> impl Iterator<Item = Self> {
        Self::draws_from(cfg.enabled.then(|| key.rng(Stream::Rig)), cfg)
    }

    /// The motions of a clip (one rig for all its frames), as [`RigMotion::draws`] from the
    /// clip's rig stream.
    pub fn clip_draws(key: &crate::ClipKey, cfg: &RigConfig) -> impl Iterator<Item = Self> {
        Self::draws_from(cfg.enabled.then(|| key.rng(Stream::Rig)), cfg)
    }

    fn draws_from(mut rng: Option<rand_pcg::Pcg64>, cfg: &RigConfig) -> impl Iterator<Item = Self> + use<> {
        let cfg = cfg.clone();
        let mut first = true;
        std::iter::from_fn(move || {
            let Some(rng) = rng.as_mut() else {
                return std::mem::take(&mut first).then(Self::default);
            };
            let mut one = |max: f64| {
                let on = rng.random_bool(cfg.p_on);
                let v = if max > 0.0 { rng.random_range(-max..=max) } else { 0.0 };
                if on { v } else { 0.0 }
            };
            Some(Self {
                pitch_deg: one(cfg.pitch_max_deg),
                roll_deg: one(cfg.roll_max_deg),
                forward_m: one(cfg.forward_max_m),
                yaw_deg: one(cfg.yaw_max_deg),
                lateral_m: one(cfg.lateral_max_m),
                vertical_m: one(cfg.vertical_max_m),
            })
        })
    }

    /// [pitch_deg, roll_deg, forward_m, yaw_deg, lateral_m, vertical_m]: the `rig` of the
    /// info files and the Python samples.
    pub fn components(&self) -> [f64; 6] {
        [self.pitch_deg, self.roll_deg, self.forward_m, self.yaw_deg, self.lateral_m, self.vertical_m]
    }

    /// Whether the rig does not move.
    pub fn is_identity(&self) -> bool {
        self.components().iter().all(|v| *v == 0.0)
    }

    /// Where the moved rig's frame sits in the nominal vehicle frame.
    pub fn vehicle_from_moved(&self) -> Rigid3<Vehicle, MovedVehicle> {
        let r = DMat3::from_rotation_z(self.yaw_deg.to_radians())
            * DMat3::from_rotation_y(self.pitch_deg.to_radians())
            * DMat3::from_rotation_x(-self.roll_deg.to_radians());
        Rigid3::from_parts(r, DVec3::new(self.forward_m, self.lateral_m, self.vertical_m))
    }

    /// Camera `cam` of the moved rig, posed in the nominal vehicle frame (what it really sees).
    pub fn moved_camera(&self, cam: &PinholeCamera) -> PinholeCamera {
        let vehicle_from_camera = self.vehicle_from_moved().then_from(&cam.vehicle_from_camera.cast_frames());
        PinholeCamera { vehicle_from_camera, ..*cam }
    }

    /// The moved rig: every camera of `rig` moved ([`RigMotion::moved_camera`]).
    pub fn moved_rig(&self, rig: &Rig) -> Rig {
        rig.map(|_, cam| self.moved_camera(cam))
    }

    /// A box of the nominal vehicle frame in the moved rig's frame: centre moved, heading from
    /// the rotated heading axis (the tilt the rig adds is the motion's pitch and roll, recorded in
    /// the sample, not in the box).
    pub fn move_box(&self, b: &Box3) -> Box3<MovedVehicle> {
        b.transformed(&self.vehicle_from_moved().inverse())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use ringaug_geometry::Point3;

    #[test]
    fn signs_follow_the_documented_convention() {
        // Positive pitch tips the forward axis down; positive roll lowers the left side.
        let pitch = RigMotion { pitch_deg: 2.0, ..RigMotion::default() }.vehicle_from_moved();
        assert!(pitch.rotation().x_axis.z < 0.0);
        let roll = RigMotion { roll_deg: 2.0, ..RigMotion::default() }.vehicle_from_moved();
        assert!(roll.rotation().y_axis.z < 0.0);
        // A forward shift: a point 10 m ahead is 8 m ahead of the moved rig.
        let m = RigMotion { forward_m: 2.0, ..RigMotion::default() };
        let b =
            Box3 { center: Point3::new(10.0, 0.0, 1.0), length: 4.0, width: 2.0, height: 1.5, heading: 0.3 };
        let moved = m.move_box(&b);
        assert!((moved.center.x() - 8.0).abs() < 1e-12 && (moved.heading - 0.3).abs() < 1e-12);
    }

    #[test]
    fn a_moved_rig_moves_every_camera_and_keeps_its_names() {
        let cam = |yaw: f64| PinholeCamera {
            intrinsics: ringaug_geometry::PinholeIntrinsics {
                f_x_px: 50.0,
                f_y_px: 50.0,
                c_x_px: 50.0,
                c_y_px: 40.0,
            },
            width_px: 100,
            height_px: 80,
            vehicle_from_camera: Rigid3::from_parts(DMat3::from_rotation_z(yaw), DVec3::new(1.5, 0.0, 2.0)),
        };
        let rig = Rig::new(vec![
            (ringaug_core::CameraName::Front, cam(0.0)),
            (ringaug_core::CameraName::SideLeft, cam(1.5)),
        ])
        .unwrap();
        let m = RigMotion { pitch_deg: 1.0, forward_m: -0.5, ..RigMotion::default() };
        let moved = m.moved_rig(&rig);
        assert_eq!(moved.names(), rig.names());
        for ((_, a), (_, b)) in rig.iter().zip(moved.iter()) {
            assert_eq!(*b, m.moved_camera(a));
            // The camera centre moves with the rig: 0.5 m back along the vehicle x axis, and
            // the pitch about the vehicle origin.
            let dx = b.vehicle_from_camera.translation().x - a.vehicle_from_camera.translation().x;
            assert!((dx + 0.5).abs() < 0.05, "{dx}");
        }
    }

    #[test]
    fn draws_are_a_function_of_the_key_and_gated() {
        let cfg = RigConfig::default();
        let draws: Vec<RigMotion> =
            (0..400).map(|i| RigMotion::draw(&SampleKey::new(3, 1, i), &cfg)).collect();
        assert_eq!(draws[7], RigMotion::draw(&SampleKey::new(3, 1, 7), &cfg));
        let on = draws.iter().filter(|m| m.pitch_deg != 0.0).count();
        assert!((150..250).contains(&on), "pitch on in {on} of 400");
        assert!(
            draws.iter().all(|m| m.pitch_deg.abs() <= 2.0 && m.forward_m.abs() <= 2.0 && m.yaw_deg == 0.0)
        );
        assert!(RigMotion::draw(&SampleKey::new(3, 1, 7), &RigConfig::off()).is_identity());
    }
}
