//! Camera-visibility filter for ground truth.
//!
//! The nuScenes devkit scores every GT box in range because nuScenes' six cameras see 360°.
//! Waymo's five cameras see only the front ~230°, so GT that no camera sees must not count as a
//! miss. A [`Visibility`] decides this from the GT box **centre** in the vehicle frame; a GT box
//! whose centre it rejects is removed before scoring, exactly like a box beyond the range.
//! Predictions are not filtered: a camera-only detector that predicts boxes behind the car gets
//! false positives for them.

use std::f64::consts::PI;
use std::path::Path;

use serde::Deserialize;

use crate::error::EvalError;

/// Decides whether a point (a GT box centre, vehicle frame, metres) is seen by some camera.
pub trait Visibility: Send + Sync {
    /// `true` when some camera sees the point `[x, y, z]` (vehicle frame, metres).
    fn sees(&self, p_vehicle: [f64; 3]) -> bool;
}

/// One camera's horizontal field of view as seen from the vehicle origin.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraFov {
    /// Camera name (for messages and reports).
    pub name: String,
    /// Optical axis azimuth in the vehicle frame, radians, counter-clockwise from +x.
    pub yaw_rad: f64,
    /// Half the horizontal field of view, radians.
    pub half_hfov_rad: f64,
}

/// The simplest [`Visibility`]: a point is seen when its azimuth `atan2(y, x)` from the vehicle
/// origin lies within `half_hfov` of some camera's yaw (borders included).
///
/// This ignores the cameras' offset from the origin (~1.5 m forward on Waymo), distortion and the
/// vertical field of view, so it misjudges only boxes very near the car or at the edge of a
/// field of view. Heights are not checked.
#[derive(Debug, Clone, PartialEq)]
pub struct AzimuthFov {
    /// The cameras.
    pub cameras: Vec<CameraFov>,
}

#[derive(Deserialize)]
struct RigFile {
    cameras: Vec<RigCamera>,
}

#[derive(Deserialize)]
struct RigCamera {
    name: String,
    yaw_deg: f64,
    hfov_deg: f64,
}

impl AzimuthFov {
    /// Builds from `(name, yaw_deg, hfov_deg)` triples; the full HFOV, not the half.
    pub fn from_degrees<'a>(cameras: impl IntoIterator<Item = (&'a str, f64, f64)>) -> Result<Self, String> {
        let mut out = Vec::new();
        for (name, yaw_deg, hfov_deg) in cameras {
            if !yaw_deg.is_finite() || !hfov_deg.is_finite() || hfov_deg <= 0.0 || hfov_deg > 360.0 {
                return Err(format!(
                    "camera {name:?}: yaw_deg {yaw_deg} / hfov_deg {hfov_deg} invalid (hfov must be in (0, 360])"
                ));
            }
            out.push(CameraFov {
                name: name.to_owned(),
                yaw_rad: yaw_deg.to_radians(),
                half_hfov_rad: (hfov_deg / 2.0).to_radians(),
            });
        }
        if out.is_empty() {
            return Err("no cameras".into());
        }
        Ok(Self { cameras: out })
    }

    /// Parses `{"cameras": [{"name": "FRONT", "yaw_deg": 0.2, "hfov_deg": 50.3}, ...]}`.
    pub fn from_json_str(text: &str) -> Result<Self, String> {
        let rig: RigFile = serde_json::from_str(text).map_err(|e| e.to_string())?;
        Self::from_degrees(rig.cameras.iter().map(|c| (c.name.as_str(), c.yaw_deg, c.hfov_deg)))
    }

    /// Reads a rig JSON file (see [`AzimuthFov::from_json_str`]).
    pub fn load(path: impl AsRef<Path>) -> Result<Self, EvalError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|source| EvalError::Io { file: path.to_path_buf(), source })?;
        Self::from_json_str(&text).map_err(|message| EvalError::Rig { file: path.to_path_buf(), message })
    }
}

impl Visibility for AzimuthFov {
    fn sees(&self, p_vehicle: [f64; 3]) -> bool {
        let az = p_vehicle[1].atan2(p_vehicle[0]);
        self.cameras.iter().any(|c| {
            let d = (az - c.yaw_rad + PI).rem_euclid(2.0 * PI) - PI;
            d.abs() <= c.half_hfov_rad
        })
    }
}
