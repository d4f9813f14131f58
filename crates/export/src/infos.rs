//! mmdet3d 1.x info files (`WaymoDataset`, camera-only, `frame_based`): the keys and
//! conventions of petr-mmdet3d.md §6.1, written as JSON (mmengine loads `.json` infos).
//!
//! * `images` in mmdet3d's view order FRONT, FRONT_LEFT, FRONT_RIGHT, SIDE_LEFT, SIDE_RIGHT (a
//!   struct, so the order is fixed); `cam2img`, `lidar2cam`, `lidar2img` 4×4 with last row
//!   (0, 0, 0, 1), `lidar2img = cam2img · lidar2cam`; "lidar" is the Waymo vehicle frame.
//! * `instances`: `bbox_3d` = [x, y, z_bottom, l, w, h, yaw] (mmdet3d's LiDAR box, bottom
//!   centre), `bbox_label_3d` ∈ {0 Car, 1 Pedestrian, 2 Cyclist}; the same keys in every
//!   instance, none but the label key containing "label".

use ringaug_decode::{CameraName, ObjectClass};
use ringaug_geometry::{Box3, MmdetBox, PinholeCamera};
use serde::{Deserialize, Serialize};

/// `WaymoDataset.METAINFO['classes']`: a label indexes this list.
pub const CLASSES: [&str; 3] = ["Car", "Pedestrian", "Cyclist"];

/// The info-file label of a class (`None` for classes mmdet3d's Waymo set lacks).
pub fn label_of(class: ObjectClass) -> Option<i64> {
    match class {
        ObjectClass::Vehicle => Some(0),
        ObjectClass::Pedestrian => Some(1),
        ObjectClass::Cyclist => Some(2),
        _ => None,
    }
}

/// The class of an mmdet3d class name (`Car`, `Pedestrian`, `Cyclist`).
pub fn class_of_name(name: &str) -> Option<ObjectClass> {
    match name {
        "Car" => Some(ObjectClass::Vehicle),
        "Pedestrian" => Some(ObjectClass::Pedestrian),
        "Cyclist" => Some(ObjectClass::Cyclist),
        _ => None,
    }
}

/// mmdet3d's camera key of a Waymo camera.
pub fn camera_key(name: CameraName) -> &'static str {
    match name {
        CameraName::Front => "CAM_FRONT",
        CameraName::FrontLeft => "CAM_FRONT_LEFT",
        CameraName::FrontRight => "CAM_FRONT_RIGHT",
        CameraName::SideLeft => "CAM_SIDE_LEFT",
        CameraName::SideRight => "CAM_SIDE_RIGHT",
    }
}

/// A whole info file.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct InfoFile {
    /// Identical in every file of a run (ConcatDataset compares them).
    pub metainfo: MetaInfo,
    /// The samples, in training order.
    pub data_list: Vec<InfoSample>,
}

/// `metainfo`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct MetaInfo {
    /// `waymo`.
    pub dataset: String,
    /// `ringaug-1`.
    pub version: String,
    /// `mmdet3d_v1.4`.
    pub info_version: String,
    /// [`CLASSES`].
    pub classes: Vec<String>,
    /// What produced the file (the manifest's identity block).
    pub ringaug: serde_json::Value,
}

impl MetaInfo {
    /// The metainfo of a run described by `ringaug`.
    pub fn new(ringaug: serde_json::Value) -> Self {
        Self {
            dataset: "waymo".into(),
            version: "ringaug-1".into(),
            info_version: "mmdet3d_v1.4".into(),
            classes: CLASSES.iter().map(|c| (*c).to_string()).collect(),
            ringaug,
        }
    }
}

/// One frame (`data_list[i]`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct InfoSample {
    /// Informational (mmengine overwrites it with the dataset position): epoch · N + index.
    pub sample_idx: u64,
    /// The segment.
    pub context_name: String,
    /// `Frame.timestamp_micros` of the scene.
    pub timestamp: i64,
    /// The five views.
    pub images: Images,
    /// The labels.
    pub instances: Vec<Instance>,
    /// Where the sample came from.
    pub ringaug: SampleMeta,
}

/// The views, in mmdet3d's order.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[allow(non_snake_case, missing_docs)]
pub struct Images {
    pub CAM_FRONT: InfoCamera,
    pub CAM_FRONT_LEFT: InfoCamera,
    pub CAM_FRONT_RIGHT: InfoCamera,
    pub CAM_SIDE_LEFT: InfoCamera,
    pub CAM_SIDE_RIGHT: InfoCamera,
}

impl Images {
    /// From five views in Waymo's camera order.
    pub fn from_views(mut v: Vec<InfoCamera>) -> Option<Self> {
        if v.len() != 5 {
            return None;
        }
        let right = v.pop()?;
        let left = v.pop()?;
        let front_right = v.pop()?;
        let front_left = v.pop()?;
        let front = v.pop()?;
        Some(Self {
            CAM_FRONT: front,
            CAM_FRONT_LEFT: front_left,
            CAM_FRONT_RIGHT: front_right,
            CAM_SIDE_LEFT: left,
            CAM_SIDE_RIGHT: right,
        })
    }

    /// The views in Waymo's (= mmdet3d's) order.
    pub fn views(&self) -> [&InfoCamera; 5] {
        [
            &self.CAM_FRONT,
            &self.CAM_FRONT_LEFT,
            &self.CAM_FRONT_RIGHT,
            &self.CAM_SIDE_LEFT,
            &self.CAM_SIDE_RIGHT,
        ]
    }
}

/// One view.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct InfoCamera {
    /// JPEG, relative to the output folder (the config's `data_root`).
    pub img_path: String,
    /// Height (px).
    pub height: u32,
    /// Width (px).
    pub width: u32,
    /// Intrinsics of the written view, 4×4.
    pub cam2img: [[f64; 4]; 4],
    /// OpenCV camera from vehicle, 4×4 (the nominal calibration, also after rig motion).
    pub lidar2cam: [[f64; 4]; 4],
    /// `cam2img · lidar2cam`.
    pub lidar2img: [[f64; 4]; 4],
    /// Depth along the optical axis, 16-bit PNG, m × 256 (0 = unknown), when written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth_path: Option<String>,
    /// Observed mask, 8-bit PNG (255 = some source pixel explains it), when written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observed_path: Option<String>,
    /// Object ids, 16-bit PNG: k = 1 + the index into `instances`, 0 = none, when written.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ids_path: Option<String>,
}

impl InfoCamera {
    /// The matrices of `cam` with the image at `img_path`.
    pub fn new(cam: &PinholeCamera, img_path: String) -> Self {
        let cam2img = cam.cam2img();
        let lidar2cam = cam.camera_from_vehicle().to_rows();
        Self {
            img_path,
            height: cam.height_px,
            width: cam.width_px,
            cam2img,
            lidar2cam,
            lidar2img: matmul(&cam2img, &lidar2cam),
            depth_path: None,
            observed_path: None,
            ids_path: None,
        }
    }
}

/// 4×4 product.
pub fn matmul(a: &[[f64; 4]; 4], b: &[[f64; 4]; 4]) -> [[f64; 4]; 4] {
    let mut out = [[0.0; 4]; 4];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    out
}

/// One label.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Instance {
    /// [x, y, z_bottom, l, w, h, yaw], vehicle frame (after rig motion, the moved rig's).
    pub bbox_3d: [f64; 7],
    /// 0 Car, 1 Pedestrian, 2 Cyclist.
    pub bbox_label_3d: i64,
    /// Inserted by recomposition (false: an original label of the scene).
    pub inserted: bool,
}

impl Instance {
    /// The label of `box3` of `class`, if mmdet3d's Waymo classes hold it.
    pub fn new(class: ObjectClass, box3: &Box3, inserted: bool) -> Option<Self> {
        Some(Self { bbox_3d: MmdetBox::from(box3).to_array(), bbox_label_3d: label_of(class)?, inserted })
    }
}

/// Provenance of a sample.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SampleMeta {
    /// Epoch (absent in a validation export).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub epoch: Option<u64>,
    /// Index into the scene database.
    pub index: u64,
    /// Frame within its segment.
    pub frame: usize,
    /// The empty scene.
    pub empty: bool,
    /// Rig motion `[pitch_deg, roll_deg, forward_m, yaw_deg, lateral_m, vertical_m]` (zero in
    /// a validation export).
    pub rig: [f64; 6],
}
