//! The v2 components this crate reads and writes: their directory tags, column names and Arrow
//! types, exactly as Waymo's `v2/perception` component classes define them (`Component.schema()`:
//! key columns `key.*` shared across components, data columns `[ComponentClass].path.to.field`).

use arrow_schema::{DataType, Field, Schema};
use std::sync::Arc;

/// A v2 perception component that a ring frame is made of.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Component {
    /// `camera_image`: JPEG, pose and timing per (frame, camera).
    CameraImage,
    /// `camera_calibration`: intrinsics, extrinsic and size per (segment, camera).
    CameraCalibration,
    /// `camera_segmentation`: panoptic labels per (frame, camera), PVPS frames only.
    CameraSegmentation,
    /// `lidar`: both returns' range images per (frame, laser), not compressed.
    Lidar,
    /// `lidar_calibration`: extrinsic and beam inclinations per (segment, laser).
    LidarCalibration,
    /// `lidar_pose`: the per-pixel vehicle pose image per (frame, laser), TOP only.
    LidarPose,
    /// `lidar_camera_projection`: both returns' camera projections per (frame, laser).
    LidarCameraProjection,
    /// `lidar_box`: 3D labels per (frame, object).
    LidarBox,
    /// `lidar_camera_synced_box`: the label box moved to the most visible camera's time.
    LidarCameraSyncedBox,
    /// `camera_box`: native 2D labels per (frame, camera, object).
    CameraBox,
    /// `projected_lidar_box`: Waymo's projections of the 3D labels per (frame, camera, object).
    ProjectedLidarBox,
    /// `vehicle_pose`: `world_from_vehicle` per frame; its timestamps define the frames.
    VehiclePose,
    /// `stats`: time of day, location, weather per frame.
    Stats,
}

impl Component {
    /// Every component, in the order their folders are listed.
    pub const ALL: [Component; 13] = [
        Component::CameraImage,
        Component::CameraCalibration,
        Component::CameraSegmentation,
        Component::Lidar,
        Component::LidarCalibration,
        Component::LidarPose,
        Component::LidarCameraProjection,
        Component::LidarBox,
        Component::LidarCameraSyncedBox,
        Component::CameraBox,
        Component::ProjectedLidarBox,
        Component::VehiclePose,
        Component::Stats,
    ];

    /// The folder name under the dataset root (`<root>/<tag>/<segment>.parquet`).
    pub fn tag(self) -> &'static str {
        match self {
            Component::CameraImage => "camera_image",
            Component::CameraCalibration => "camera_calibration",
            Component::CameraSegmentation => "camera_segmentation",
            Component::Lidar => "lidar",
            Component::LidarCalibration => "lidar_calibration",
            Component::LidarPose => "lidar_pose",
            Component::LidarCameraProjection => "lidar_camera_projection",
            Component::LidarBox => "lidar_box",
            Component::LidarCameraSyncedBox => "lidar_camera_synced_box",
            Component::CameraBox => "camera_box",
            Component::ProjectedLidarBox => "projected_lidar_box",
            Component::VehiclePose => "vehicle_pose",
            Component::Stats => "stats",
        }
    }

    /// Waymo's component class, the prefix of its data columns.
    pub fn class(self) -> &'static str {
        match self {
            Component::CameraImage => "CameraImageComponent",
            Component::CameraCalibration => "CameraCalibrationComponent",
            Component::CameraSegmentation => "CameraSegmentationLabelComponent",
            Component::Lidar => "LiDARComponent",
            Component::LidarCalibration => "LiDARCalibrationComponent",
            Component::LidarPose => "LiDARPoseComponent",
            Component::LidarCameraProjection => "LiDARCameraProjectionComponent",
            Component::LidarBox => "LiDARBoxComponent",
            Component::LidarCameraSyncedBox => "LiDARCameraSyncedBoxComponent",
            Component::CameraBox => "CameraBoxComponent",
            Component::ProjectedLidarBox => "ProjectedLiDARBoxComponent",
            Component::VehiclePose => "VehiclePoseComponent",
            Component::Stats => "StatsComponent",
        }
    }

    /// The full name of data column `field` (`[Class].field`).
    pub fn column(self, field: &str) -> String {
        format!("[{}].{field}", self.class())
    }

    /// Whether the component has one row per frame (or per frame and sensor or object), rather
    /// than per segment.
    pub fn per_frame(self) -> bool {
        !matches!(self, Component::CameraCalibration | Component::LidarCalibration)
    }

    /// The key columns, in Waymo's order.
    pub fn keys(self) -> &'static [&'static str] {
        match self {
            Component::CameraImage | Component::CameraSegmentation => &[SEGMENT, TIMESTAMP, CAMERA],
            Component::CameraCalibration => &[SEGMENT, CAMERA],
            Component::Lidar | Component::LidarPose | Component::LidarCameraProjection => {
                &[SEGMENT, TIMESTAMP, LASER]
            }
            Component::LidarCalibration => &[SEGMENT, LASER],
            Component::LidarBox | Component::LidarCameraSyncedBox => &[SEGMENT, TIMESTAMP, LASER_OBJECT],
            Component::CameraBox => &[SEGMENT, TIMESTAMP, CAMERA, CAMERA_OBJECT],
            Component::ProjectedLidarBox => &[SEGMENT, TIMESTAMP, CAMERA, LASER_OBJECT],
            Component::VehiclePose | Component::Stats => &[SEGMENT, TIMESTAMP],
        }
    }

    /// The data columns (without the class prefix) and their Arrow types, in Waymo's order.
    pub fn fields(self) -> Vec<(&'static str, DataType)> {
        use DataType::{Binary, Boolean, Float32, Float64, Int8, Int32, Int64, Utf8};
        let transform = || fixed_list(Float64, 16);
        let shape = || fixed_list(Int32, 3);
        let vec3 = |p: &'static [&'static str; 3], t: DataType| p.iter().map(move |n| (*n, t.clone()));
        match self {
            Component::CameraImage => vec![
                ("image", Binary),
                ("pose.transform", transform()),
                ("velocity.linear_velocity.x", Float32),
                ("velocity.linear_velocity.y", Float32),
                ("velocity.linear_velocity.z", Float32),
                ("velocity.angular_velocity.x", Float64),
                ("velocity.angular_velocity.y", Float64),
                ("velocity.angular_velocity.z", Float64),
                ("pose_timestamp", Float64),
                ("rolling_shutter_params.shutter", Float64),
                ("rolling_shutter_params.camera_trigger_time", Float64),
                ("rolling_shutter_params.camera_readout_done_time", Float64),
            ],
            Component::CameraCalibration => {
                let mut f: Vec<(&'static str, DataType)> = INTRINSIC.iter().map(|n| (*n, Float64)).collect();
                f.extend([
                    ("extrinsic.transform", transform()),
                    ("width", Int32),
                    ("height", Int32),
                    ("rolling_shutter_direction", Int8),
                ]);
                f
            }
            Component::CameraSegmentation => vec![
                ("panoptic_label_divisor", Int32),
                ("panoptic_label", Binary),
                ("instance_id_to_global_id_mapping.local_instance_ids", list(Int32)),
                ("instance_id_to_global_id_mapping.global_instance_ids", list(Int32)),
                ("instance_id_to_global_id_mapping.is_tracked", list(Boolean)),
                ("sequence_id", Utf8),
                ("num_cameras_covered", Binary),
            ],
            Component::Lidar | Component::LidarCameraProjection => vec![
                ("range_image_return1.values", list(Float32)),
                ("range_image_return1.shape", shape()),
                ("range_image_return2.values", list(Float32)),
                ("range_image_return2.shape", shape()),
            ],
            Component::LidarPose => {
                vec![("range_image_return1.values", list(Float32)), ("range_image_return1.shape", shape())]
            }
            Component::LidarCalibration => vec![
                ("extrinsic.transform", transform()),
                ("beam_inclination.min", Float64),
                ("beam_inclination.max", Float64),
                ("beam_inclination.values", list(Float64)),
            ],
            Component::LidarBox => {
                let mut f: Vec<(&'static str, DataType)> = BOX3.iter().map(|n| (*n, Float64)).collect();
                f.extend([
                    ("type", Int8),
                    ("num_lidar_points_in_box", Int64),
                    ("num_top_lidar_points_in_box", Int64),
                ]);
                f.extend(vec3(&["speed.x", "speed.y", "speed.z"], Float64));
                f.extend(vec3(&["acceleration.x", "acceleration.y", "acceleration.z"], Float64));
                f.extend([("difficulty_level.detection", Int8), ("difficulty_level.tracking", Int8)]);
                f
            }
            Component::LidarCameraSyncedBox => {
                let mut f = vec![("most_visible_camera_name", Int8)];
                f.extend(SYNCED_BOX3.iter().map(|n| (*n, Float64)));
                f
            }
            Component::CameraBox => {
                let mut f: Vec<(&'static str, DataType)> = BOX2.iter().map(|n| (*n, Float64)).collect();
                f.extend([
                    ("type", Int8),
                    ("difficulty_level.detection", Int8),
                    ("difficulty_level.tracking", Int8),
                ]);
                f
            }
            Component::ProjectedLidarBox => {
                let mut f: Vec<(&'static str, DataType)> = BOX2.iter().map(|n| (*n, Float64)).collect();
                f.push(("type", Int8));
                f
            }
            Component::VehiclePose => vec![("world_from_vehicle.transform", transform())],
            Component::Stats => vec![
                ("time_of_day", Utf8),
                ("location", Utf8),
                ("weather", Utf8),
                ("lidar_object_counts.types", list(Int8)),
                ("lidar_object_counts.counts", list(Int32)),
                ("camera_object_counts.types", list(Int8)),
                ("camera_object_counts.counts", list(Int32)),
            ],
        }
    }

    /// The Arrow schema Waymo writes: the keys, then the data columns, every field nullable.
    pub fn schema(self) -> Arc<Schema> {
        let keys = self.keys().iter().map(|k| Field::new(*k, key_type(k), true));
        let data = self.fields().into_iter().map(|(name, t)| Field::new(self.column(name), t, true));
        Arc::new(Schema::new(keys.chain(data).collect::<Vec<_>>()))
    }
}

impl std::fmt::Display for Component {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.tag())
    }
}

/// `key.segment_context_name` (string).
pub const SEGMENT: &str = "key.segment_context_name";
/// `key.frame_timestamp_micros` (int64).
pub const TIMESTAMP: &str = "key.frame_timestamp_micros";
/// `key.camera_name` (int8, Waymo's `CameraName` enum value).
pub const CAMERA: &str = "key.camera_name";
/// `key.laser_name` (int8, Waymo's `LaserName` enum value).
pub const LASER: &str = "key.laser_name";
/// `key.laser_object_id` (string).
pub const LASER_OBJECT: &str = "key.laser_object_id";
/// `key.camera_object_id` (string).
pub const CAMERA_OBJECT: &str = "key.camera_object_id";

/// The camera intrinsics in v1's order (`CameraCalibration.intrinsic[0..9]`).
pub const INTRINSIC: [&str; 9] = [
    "intrinsic.f_u",
    "intrinsic.f_v",
    "intrinsic.c_u",
    "intrinsic.c_v",
    "intrinsic.k1",
    "intrinsic.k2",
    "intrinsic.p1",
    "intrinsic.p2",
    "intrinsic.k3",
];

/// A 3D box: centre, size (x = length, y = width, z = height), heading.
pub const BOX3: [&str; 7] =
    ["box.center.x", "box.center.y", "box.center.z", "box.size.x", "box.size.y", "box.size.z", "box.heading"];

/// The camera-synced 3D box, in the order of [`BOX3`].
pub const SYNCED_BOX3: [&str; 7] = [
    "camera_synced_box.center.x",
    "camera_synced_box.center.y",
    "camera_synced_box.center.z",
    "camera_synced_box.size.x",
    "camera_synced_box.size.y",
    "camera_synced_box.size.z",
    "camera_synced_box.heading",
];

/// An axis-aligned 2D box in pixels: centre and size (x along u, y along v).
pub const BOX2: [&str; 4] = ["box.center.x", "box.center.y", "box.size.x", "box.size.y"];

fn key_type(key: &str) -> DataType {
    match key {
        TIMESTAMP => DataType::Int64,
        CAMERA | LASER => DataType::Int8,
        _ => DataType::Utf8,
    }
}

fn list(item: DataType) -> DataType {
    DataType::List(Arc::new(Field::new("item", item, true)))
}

fn fixed_list(item: DataType, n: i32) -> DataType {
    DataType::FixedSizeList(Arc::new(Field::new("item", item, true)), n)
}
