//! A per-frame summary: what `ringaug inspect` prints.

use crate::frame::RingFrame;
use crate::lidar::{LidarError, point_cloud};
use crate::names::ObjectClass;
use serde::Serialize;
use std::collections::BTreeMap;

/// Size of one camera's image.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CameraSummary {
    /// Waymo's name, e.g. `"FRONT"`.
    pub name: String,
    /// Width (px), from the JPEG header when the image is present, else the calibration.
    pub width: u32,
    /// Height (px).
    pub height: u32,
}

/// One frame, summarised.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct FrameSummary {
    /// Segment id.
    pub segment: String,
    /// Frame start time (µs).
    pub timestamp_micros: i64,
    /// Cameras in Waymo's order.
    pub cameras: Vec<CameraSummary>,
    /// Number of 3D labels.
    pub laser_labels: usize,
    /// 3D labels per class (`vehicle`, `pedestrian`, `cyclist`, `sign`, plus `unknown` if any).
    pub labels_by_class: BTreeMap<&'static str, usize>,
    /// LiDAR points over all sensors and both returns.
    pub lidar_points: usize,
}

impl FrameSummary {
    /// Summarise a frame (decodes its range images to count points).
    pub fn of(frame: &RingFrame) -> Result<Self, LidarError> {
        let cameras = frame
            .cameras
            .values()
            .map(|c| {
                let (width, height) =
                    crate::jpeg::dimensions(&c.jpeg).unwrap_or((c.model.width_px, c.model.height_px));
                CameraSummary { name: c.name.as_str().to_string(), width, height }
            })
            .collect();
        let mut labels_by_class: BTreeMap<&'static str, usize> =
            [ObjectClass::Vehicle, ObjectClass::Pedestrian, ObjectClass::Cyclist, ObjectClass::Sign]
                .into_iter()
                .map(|c| (c.as_str(), 0))
                .collect();
        for l in &frame.labels {
            *labels_by_class.entry(l.class.as_str()).or_default() += 1;
        }
        Ok(Self {
            segment: frame.segment.clone(),
            timestamp_micros: frame.timestamp_micros,
            cameras,
            laser_labels: frame.labels.len(),
            labels_by_class,
            lidar_points: point_cloud(frame)?.len(),
        })
    }

    /// Human-readable text, a few lines.
    pub fn to_text(&self) -> String {
        let cams: Vec<String> =
            self.cameras.iter().map(|c| format!("{} {}x{}", c.name, c.width, c.height)).collect();
        let classes: Vec<String> = self.labels_by_class.iter().map(|(k, v)| format!("{k} {v}")).collect();
        format!(
            "segment {}  timestamp_micros {}\n  cameras: {}\n  laser labels: {} ({})\n  lidar points: {}\n",
            self.segment,
            self.timestamp_micros,
            cams.join(", "),
            self.laser_labels,
            classes.join(", "),
            self.lidar_points
        )
    }
}
