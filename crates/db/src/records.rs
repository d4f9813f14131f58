//! The records of the scene and object indexes (`scenes/<segment>.json`,
//! `objects/<segment>.json`): what each frame, camera, label and object stores, and where its
//! blobs are.

use crate::pack::Blob;
use ringaug_core::ObjectClass;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Object masks are grown by this much before removal, so that fringe pixels the mask missed
/// do not bleed object colours into the inpainted hole.
pub const REMOVAL_DILATION_PX: usize = 4;

/// A 3D label as stored in the scene index.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct LabelRecord {
    /// Tracking id.
    pub id: String,
    /// `vehicle`, `pedestrian`, `cyclist`, `sign`, `unknown`.
    pub class: String,
    /// Waymo box [x, y, z, length, width, height, heading], vehicle frame.
    pub box_waymo: [f64; 7],
    /// LiDAR points inside, as labelled.
    pub num_lidar_points_in_box: Option<i32>,
}

/// The object-free scene of one camera over a rectangle holding every changed pixel: since
/// 2026-12-22 the whole image (databases built before hold the bounding rectangle of the object
/// masks, grown by the removal dilation).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct EmptyPatch {
    /// Left column.
    pub x: u32,
    /// Top row.
    pub y: u32,
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Inpainted RGB inside the rectangle (JPEG).
    pub rgb: Blob,
    /// Empty-scene depth inside the rectangle (16-bit PNG, m × 256).
    pub depth: Blob,
    /// Per pixel inside the rectangle, where the empty scene came from (8-bit PNG: 0 the
    /// frame's own pixel, 1 another frame, 2 inpainted). Absent in databases built before
    /// empty scenes took pixels from other frames.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<Blob>,
}

/// One rectified camera of a frame.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CameraRecord {
    /// `FRONT`, …
    pub name: String,
    /// Width (px).
    pub width: u32,
    /// Height (px).
    pub height: u32,
    /// Pinhole intrinsics as a 4×4 (mmdet3d's `cam2img`).
    pub cam2img: [[f64; 4]; 4],
    /// OpenCV camera pose in the vehicle frame.
    pub vehicle_from_camera: [[f64; 4]; 4],
    /// Rectified image (JPEG).
    pub rgb: Blob,
    /// Dense depth (16-bit PNG, m × 256, 0 = unknown).
    pub depth: Blob,
    /// Instance mask (16-bit PNG, k = the frame's k-th label, 0 = background).
    pub mask: Blob,
    /// What differs in the empty scene; `None` when no object is masked.
    pub empty: Option<EmptyPatch>,
}

/// One frame of the scene database.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct FrameRecord {
    /// Index in the segment.
    pub index: usize,
    /// `Frame.timestamp_micros`.
    pub timestamp_micros: i64,
    /// `Frame.pose` as rows.
    pub global_from_vehicle: [[f64; 4]; 4],
    /// Ground plane [a, b, c, d] in the vehicle frame.
    pub ground_plane: [f64; 4],
    /// Whether the plane is the fallback (fit failed).
    pub ground_fallback: bool,
    /// Labels.
    pub labels: Vec<LabelRecord>,
    /// Cameras in Waymo's order.
    pub cameras: Vec<CameraRecord>,
    /// Freespace map (8-bit PNG, see ringaug-freespace).
    pub freespace: Option<Blob>,
}

/// `scenes/<segment>.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SceneIndex {
    /// Segment id.
    pub segment: String,
    /// Source file.
    pub source: String,
    /// Working width (px).
    pub working_width_px: u32,
    /// Cell side of the freespace maps (m).
    pub freespace_cell_m: f64,
    /// Frames.
    pub frames: Vec<FrameRecord>,
}

/// Quality figures of an object (all kept with it).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct QualityFigures {
    /// BEV distance of the box centre from the ego (m).
    pub depth_m: f64,
    /// Share of the box's surface that some camera sees in its image (the ring's A'_box / A_box).
    pub truncation: f64,
    /// A_seg / A'_box summed over the cameras the box projects into.
    pub occlusion: f64,
    /// Share of the box's projection, over every camera, that nearer surfaces hide.
    pub hidden: f64,
    /// Points in the fused model.
    pub points: usize,
    /// Pixels whose depth was rectified (eq. 1–2).
    pub rectified_pixels: usize,
}

/// One object of the object database.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ObjectRecord {
    /// Tracking id.
    pub track_id: String,
    /// Class.
    pub class: String,
    /// Box at the source frame [x, y, z, l, w, h, heading] (vehicle frame).
    pub box_waymo: [f64; 7],
    /// Source frame index.
    pub frame: usize,
    /// Cameras that contributed pixels.
    pub cameras: Vec<String>,
    /// Quality figures.
    pub figures: QualityFigures,
    /// Sparse supervision: this is the track's closest frame (or the segment is fully annotated).
    pub sparse_keep: bool,
    /// float32 N×3 points in the box frame (.npy).
    pub points: Blob,
    /// uint8 N×3 sRGB colours (.npy).
    pub colours: Blob,
    /// float32 N: side of each point's source pixel at its depth (m) (.npy).
    pub footprints: Blob,
    /// uint16 N×3: each point's source pixel [camera index (0 = FRONT), column, row] at the
    /// working resolution, from which the mesh is rebuilt (.npy).
    pub pixels: Blob,
}

/// `objects/<segment>.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ObjectIndex {
    /// Segment id.
    pub segment: String,
    /// Sparse supervision: whether this segment keeps all annotations.
    pub fully_annotated: bool,
    /// `build.mesh_max_depth_step` the models' meshes are rebuilt with.
    pub mesh_max_depth_step: f64,
    /// Objects that passed the quality filters.
    pub objects: Vec<ObjectRecord>,
}

/// Sparse supervision's annotations: per track, the frame where its box centre is closest to the
/// ego (BEV distance from the vehicle origin; the earliest such frame on a tie), among the frames
/// where it is a movable label with LiDAR points (or an unknown count). A sparsely annotated
/// segment is labelled there only; returned as track id → frame index.
pub fn sparse_label_frames(frames: &[FrameRecord]) -> BTreeMap<String, usize> {
    let mut best: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    for f in frames {
        for l in &f.labels {
            let movable = ObjectClass::parse(&l.class).is_some_and(ObjectClass::is_movable);
            if !movable || l.num_lidar_points_in_box.is_some_and(|n| n < 1) {
                continue;
            }
            let d = l.box_waymo[0].hypot(l.box_waymo[1]);
            let e = best.entry(l.id.clone()).or_insert((d, f.index));
            if d < e.0 || (d == e.0 && f.index < e.1) {
                *e = (d, f.index);
            }
        }
    }
    best.into_iter().map(|(id, (_, frame))| (id, frame)).collect()
}
