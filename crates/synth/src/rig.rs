//! The sensor rig: five cameras and five LiDARs. The default is the real calibration of the
//! Waymo sample frame; `scaled` shrinks the images (and intrinsics) for fast runs.

use crate::sample_rig::{CAMERAS, LIDARS};
use ringaug_core::Rig;
use ringaug_decode::lidar::LidarCalibration;
use ringaug_decode::{CameraName, LaserName};
use ringaug_geometry::{Rigid3, WaymoCameraModel};

/// A LiDAR with its range-image size and maximum range.
#[derive(Clone, Debug, PartialEq)]
pub struct RigLidar {
    /// Calibration as the decoder reads it.
    pub calibration: LidarCalibration,
    /// Range-image rows.
    pub height: usize,
    /// Range-image columns.
    pub width: usize,
    /// Maximum range (m).
    pub max_range_m: f64,
}

/// The synthetic vehicle's sensors: its camera rig (Waymo's lens models, in Waymo's order) and
/// its LiDARs (TOP first).
#[derive(Clone, Debug, PartialEq)]
pub struct SensorRig {
    /// FRONT, FRONT_LEFT, FRONT_RIGHT, SIDE_LEFT, SIDE_RIGHT.
    pub cameras: Rig<WaymoCameraModel>,
    /// TOP, FRONT, SIDE_LEFT, SIDE_RIGHT, REAR.
    pub lidars: Vec<RigLidar>,
}

/// Why a rig cannot be built.
#[derive(Debug, thiserror::Error)]
#[error("rig: {0}")]
pub struct SensorRigError(String);

impl SensorRig {
    /// The sample frame's calibration, images scaled by `scale` (1.0 = 1920×1280 / 1920×886).
    /// TOP is 64 × 2650 with the sample's beam inclinations and 75 m range; the short-range
    /// LiDARs are 200 × 600 with 20 m range.
    pub fn waymo_sample(scale: f64) -> Result<Self, SensorRigError> {
        if !(scale > 0.0 && scale <= 1.0) {
            return Err(SensorRigError(format!("scale must be in (0, 1], got {scale}")));
        }
        let mut cameras = Vec::new();
        for (name, intrinsic, extrinsic, w, h) in CAMERAS {
            let name = CameraName::parse(name).ok_or_else(|| SensorRigError(format!("camera {name}")))?;
            let pose = Rigid3::try_from_row_major(&extrinsic).map_err(|e| SensorRigError(e.to_string()))?;
            let model = WaymoCameraModel::new(&intrinsic, pose, i64::from(w), i64::from(h))
                .map_err(|e| SensorRigError(e.to_string()))?;
            cameras.push((name, model.scaled(scale)));
        }
        cameras.sort_by_key(|(n, _)| *n);
        let mut lidars = Vec::new();
        for (name, extrinsic, beams, min, max) in LIDARS {
            let name = LaserName::ALL
                .into_iter()
                .find(|l| l.as_str() == name)
                .ok_or_else(|| SensorRigError(format!("lidar {name}")))?;
            let top = name == LaserName::Top;
            lidars.push(RigLidar {
                calibration: LidarCalibration {
                    name,
                    vehicle_from_sensor: Rigid3::try_from_row_major(&extrinsic)
                        .map_err(|e| SensorRigError(e.to_string()))?,
                    beam_inclinations: beams.to_vec(),
                    beam_inclination_min: min,
                    beam_inclination_max: max,
                },
                height: if top { 64 } else { 200 },
                width: if top { 2650 } else { 600 },
                max_range_m: if top { 75.0 } else { 20.0 },
            });
        }
        lidars.sort_by_key(|l| l.calibration.name);
        let cameras = Rig::new(cameras).map_err(|e| SensorRigError(e.to_string()))?;
        Ok(Self { cameras, lidars })
    }
}
