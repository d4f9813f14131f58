//! mmdet3d 1.x info files (`WaymoDataset`, camera-only, `frame_based`): the keys and
//! conventions of docs/mmdet3d.md#info-schema, written as JSON (mmengine loads `.json` infos).
//!
//! * `images` in mmdet3d's view order FRONT, FRONT_LEFT, FRONT_RIGHT, SIDE_LEFT, SIDE_RIGHT (the
//!   five, or the subset a rig of fewer cameras has); `cam2img`, `lidar2cam`, `lidar2img` 4×4 with last row
//!   (0, 0, 0, 1), `lidar2img = cam2img · lidar2cam`; "lidar" is the Waymo vehicle frame.
//! * `instances`: `bbox_3d` = [x, y, z_bottom, l, w, h, yaw] (mmdet3d's LiDAR box, bottom
//!   centre), `bbox_label_3d` ∈ {0 Car, 1 Pedestrian, 2 Cyclist}; the same keys in every
//!   instance, none but the label key containing "label".

use ringaug_core::{CameraName, ObjectClass};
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
    /// The views (five, or the cameras of a subset rig).
    pub images: Images,
    /// The labels.
    pub instances: Vec<Instance>,
    /// Per view, the labels it shows, in its camera's frame (what mmdet3d's monocular
    /// pipelines read: `WaymoDataset(load_type='fov_image_based' | 'mv_image_based')`).
    pub cam_instances: CameraMap<Vec<CamInstance>>,
    /// Where the sample came from.
    pub ringaug: SampleMeta,
    /// In a clip (`ringaug epochs --clip-len`): where the frame sits in it, for temporal loaders.
    #[serde(flatten, default, skip_serializing_if = "Option::is_none")]
    pub clip: Option<ClipInfo>,
}

/// The keys of a clip's frame (`ringaug epochs --clip-len L`), the ones temporal mmdet3d loaders
/// (PETRv2, StreamPETR) read from nuScenes-style infos.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ClipInfo {
    /// This frame's token: `e<epoch>-c<clip>-f<k>`.
    pub token: String,
    /// The previous frame's token in the clip ("" for the first).
    pub prev: String,
    /// The next frame's token in the clip ("" for the last).
    pub next: String,
    /// The clip's token, one per clip: `e<epoch>-c<clip>`.
    pub scene_token: String,
    /// Position in the clip, 0 … L − 1.
    pub frame_idx: usize,
    /// Frames in the clip (L).
    pub clip_len: usize,
    /// Global from ego, 4×4: the frame's pose times the rig motion (the ego frame is the
    /// moved rig's, the frame of `instances` and `lidar2cam`), so that a box of one frame taken
    /// to the global frame by its `ego2global` lands where the same object is in another's.
    pub ego2global: [[f64; 4]; 4],
}

/// One value per view, keyed by mmdet3d's camera names (`CAM_FRONT`, …), in Waymo's (=
/// mmdet3d's) order: the five of the ring, or any subset of them (one, `CAM_FRONT`, for
/// Waymo-Mono). A JSON object in that order.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraMap<T>(Vec<(CameraName, T)>);

/// The views of a sample.
pub type Images = CameraMap<InfoCamera>;

impl<T> CameraMap<T> {
    /// From values of distinct cameras (sorted into Waymo's order); `None` when there is none
    /// or a camera comes twice.
    pub fn from_views(views: Vec<(CameraName, T)>) -> Option<Self> {
        let mut v = views;
        v.sort_by_key(|(n, _)| n.index());
        let distinct = v.windows(2).all(|w| w[0].0 != w[1].0);
        (!v.is_empty() && distinct).then_some(Self(v))
    }

    /// The values in Waymo's (= mmdet3d's) order.
    pub fn views(&self) -> impl Iterator<Item = &T> {
        self.0.iter().map(|(_, v)| v)
    }

    /// The cameras, in order.
    pub fn cameras(&self) -> impl Iterator<Item = CameraName> + '_ {
        self.0.iter().map(|(n, _)| *n)
    }

    /// How many views.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Whether there is none (never, for a map from [`CameraMap::from_views`]).
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

impl<T: Serialize> Serialize for CameraMap<T> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (name, view) in &self.0 {
            m.serialize_entry(camera_key(*name), view)?;
        }
        m.end()
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for CameraMap<T> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let map = std::collections::BTreeMap::<String, T>::deserialize(d)?;
        let views = map
            .into_iter()
            .map(|(key, view)| {
                CameraName::ALL
                    .into_iter()
                    .find(|n| camera_key(*n) == key)
                    .map(|n| (n, view))
                    .ok_or_else(|| serde::de::Error::custom(format!("unknown camera key {key:?}")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Self::from_views(views).ok_or_else(|| serde::de::Error::custom("no camera"))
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
    /// In a clip: the object's id, the same in every frame of the clip and unique in it (0, 1, …
    /// in the order of [`Instance::track_id`]s sorted).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub instance_id: Option<u64>,
    /// In a clip: its track: an original's Waymo label id, `ringaug-<clip>-<k>` for an insertion.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub track_id: Option<String>,
    /// In a clip: its velocity over the ground [v_x, v_y] in the ego frame (m/s, nuScenes'
    /// `velocity`); each null where unknown (an original labelled in no neighbouring frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<[Option<f64>; 2]>,
}

impl Instance {
    /// The label of `box3` of `class`, if mmdet3d's Waymo classes hold it.
    pub fn new(class: ObjectClass, box3: &Box3, inserted: bool) -> Option<Self> {
        Some(Self {
            bbox_3d: MmdetBox::from(box3).to_array(),
            bbox_label_3d: label_of(class)?,
            inserted,
            instance_id: None,
            track_id: None,
            velocity: None,
        })
    }
}

/// One label as one view shows it (mmdet3d's `cam_instances` entry; the conventions of its
/// Waymo and nuScenes converters): a label goes to every view in which some pixel shows it.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CamInstance {
    /// 2D box [x1, y1, x2, y2] (px of the written view): the label's 3D box, clipped at 0.1 m in
    /// front of the camera, projected, its convex hull clipped to the image.
    pub bbox: [f64; 4],
    /// The class of the 2D box (= `bbox_label_3d`).
    pub bbox_label: i64,
    /// [x, y, z, l, h, w, yaw] in the OpenCV camera frame: the bottom centre, the sizes along
    /// the box's length, height and width, the yaw about the camera's y axis
    /// (`CameraInstance3DBoxes`, as `Box3DMode.convert` with `correct_yaw` makes it).
    pub bbox_3d: [f64; 7],
    /// Always true.
    pub bbox_3d_isvalid: bool,
    /// 0 Car, 1 Pedestrian, 2 Cyclist.
    pub bbox_label_3d: i64,
    /// The centre of `bbox_3d` as mmdet3d takes it (`gravity_center`: half the height above the
    /// bottom along the camera's −y) projected [u, v] (px; outside the image for a truncated
    /// object).
    pub center_2d: [f64; 2],
    /// Depth of that centre along the optical axis (m).
    pub depth: f64,
}

/// Corners of a box closer to the camera than this are clipped away before projection (m).
pub const NEAR_M: f64 = 0.1;

impl CamInstance {
    /// `instance` (of `box3`, vehicle frame) as `cam` shows it; `None` when its box has no part
    /// in front of the camera inside the image, or its centre lies behind the camera.
    pub fn new(instance: &Instance, box3: &Box3, cam: &PinholeCamera) -> Option<Self> {
        let cfv = cam.camera_from_vehicle();
        let bottom = cfv
            * ringaug_geometry::Point3::from_coords(
                box3.center.coords - ringaug_geometry::DVec3::Z * (box3.height / 2.0),
            );
        // The centre as mmdet3d takes it from a camera box (`gravity_center`): half the height
        // above the bottom along the camera's −y, so that a monocular head's centre and depth
        // lift back to this box.
        let centre = ringaug_geometry::Point3::<ringaug_geometry::OpenCvCamera>::from_coords(
            bottom.coords - ringaug_geometry::DVec3::Y * (box3.height / 2.0),
        );
        if centre.z() <= NEAR_M {
            return None;
        }
        let c2d = cam.project_camera_point(centre)?;
        let bbox = clipped_box_2d(box3, cam)?;
        let heading =
            cfv.rotation() * ringaug_geometry::DVec3::new(box3.heading.cos(), box3.heading.sin(), 0.0);
        let yaw = -heading.z.atan2(heading.x);
        Some(Self {
            bbox,
            bbox_label: instance.bbox_label_3d,
            bbox_3d: [bottom.x(), bottom.y(), bottom.z(), box3.length, box3.height, box3.width, yaw],
            bbox_3d_isvalid: true,
            bbox_label_3d: instance.bbox_label_3d,
            center_2d: [c2d.u, c2d.v],
            depth: centre.z(),
        })
    }
}

/// The 2D box of `b` in `cam`: its 12 edges clipped at [`NEAR_M`], projected, the convex hull
/// of those points clipped to the image [0, W] × [0, H]; `None` when nothing is left.
fn clipped_box_2d(b: &Box3, cam: &PinholeCamera) -> Option<[f64; 4]> {
    use ringaug_geometry::DVec2;
    let cfv = cam.camera_from_vehicle();
    let corners = b.corners().map(|c| cfv * c);
    const EDGES: [(usize, usize); 12] =
        [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7)];
    let mut pts: Vec<DVec2> = Vec::new();
    let mut push = |p: ringaug_geometry::Point3<ringaug_geometry::OpenCvCamera>| {
        if let Some(px) = cam.project_camera_point(p) {
            pts.push(DVec2::new(px.u, px.v));
        }
    };
    // The corners in front of the near plane, and where the edges cross it.
    for c in corners.iter().filter(|c| c.z() > NEAR_M) {
        push(*c);
    }
    for (i, j) in EDGES {
        let (a, c) = (corners[i], corners[j]);
        if (a.z() > NEAR_M) != (c.z() > NEAR_M) {
            let t = (NEAR_M - a.z()) / (c.z() - a.z());
            push(ringaug_geometry::Point3::from_coords(a.coords + (c.coords - a.coords) * t));
        }
    }
    pts.retain(|p| p.is_finite());
    let hull = ringaug_geometry::convex_hull(&pts);
    let (w, h) = (f64::from(cam.width_px), f64::from(cam.height_px));
    let image = [DVec2::new(0.0, 0.0), DVec2::new(w, 0.0), DVec2::new(w, h), DVec2::new(0.0, h)];
    let clipped = ringaug_geometry::convex_clip(&hull, &image);
    if clipped.len() < 3 {
        return None;
    }
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in &clipped {
        (x0, y0, x1, y1) = (x0.min(p.x), y0.min(p.y), x1.max(p.x), y1.max(p.y));
    }
    Some([x0, y0, x1, y1])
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
