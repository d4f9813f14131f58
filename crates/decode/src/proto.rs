//! Waymo Open Dataset v1 messages (proto2, package `waymo.open_dataset`): the subset ringaug
//! needs, written by hand as prost messages with Waymo's field numbers and scalar types.
//!
//! No `protoc` and no build script: these definitions are the schema. Field numbers and types
//! follow `dataset.proto`, `label.proto` and `protos/vector.proto` (what each field means:
//! docs/waymo.md#messages). Unknown fields (map features, keypoints, flow, …) are skipped by
//! prost on decode.
//! Repeated doubles that Waymo writes unpacked (`Transform.transform`, `intrinsic`,
//! `beam_inclinations`) are declared unpacked so that our writer emits the same bytes; prost
//! accepts both encodings when reading.
#![allow(missing_docs)]

use prost::Message;

/// `CameraName.Name`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum CameraNameProto {
    Unknown = 0,
    Front = 1,
    FrontLeft = 2,
    FrontRight = 3,
    SideLeft = 4,
    SideRight = 5,
    RearLeft = 6,
    Rear = 7,
    RearRight = 8,
}

/// `LaserName.Name`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum LaserNameProto {
    Unknown = 0,
    Top = 1,
    Front = 2,
    SideLeft = 3,
    SideRight = 4,
    Rear = 5,
}

/// `Label.Type`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum LabelTypeProto {
    TypeUnknown = 0,
    TypeVehicle = 1,
    TypePedestrian = 2,
    TypeSign = 3,
    TypeCyclist = 4,
}

#[derive(Clone, PartialEq, Message)]
pub struct Transform {
    /// Row-major 4×4.
    #[prost(double, repeated, packed = "false", tag = "1")]
    pub transform: Vec<f64>,
}

#[derive(Clone, PartialEq, Message)]
pub struct Velocity {
    #[prost(float, optional, tag = "1")]
    pub v_x: Option<f32>,
    #[prost(float, optional, tag = "2")]
    pub v_y: Option<f32>,
    #[prost(float, optional, tag = "3")]
    pub v_z: Option<f32>,
    #[prost(double, optional, tag = "4")]
    pub w_x: Option<f64>,
    #[prost(double, optional, tag = "5")]
    pub w_y: Option<f64>,
    #[prost(double, optional, tag = "6")]
    pub w_z: Option<f64>,
}

#[derive(Clone, PartialEq, Message)]
pub struct MatrixShape {
    #[prost(int32, repeated, packed = "false", tag = "1")]
    pub dims: Vec<i32>,
}

#[derive(Clone, PartialEq, Message)]
pub struct MatrixFloat {
    #[prost(float, repeated, packed = "true", tag = "1")]
    pub data: Vec<f32>,
    #[prost(message, optional, tag = "2")]
    pub shape: Option<MatrixShape>,
}

#[derive(Clone, PartialEq, Message)]
pub struct MatrixInt32 {
    #[prost(int32, repeated, packed = "true", tag = "1")]
    pub data: Vec<i32>,
    #[prost(message, optional, tag = "2")]
    pub shape: Option<MatrixShape>,
}

#[derive(Clone, PartialEq, Message)]
pub struct Vector3d {
    #[prost(double, optional, tag = "1")]
    pub x: Option<f64>,
    #[prost(double, optional, tag = "2")]
    pub y: Option<f64>,
    #[prost(double, optional, tag = "3")]
    pub z: Option<f64>,
}

#[derive(Clone, PartialEq, Message)]
pub struct Polygon2dProto {
    #[prost(double, repeated, packed = "false", tag = "1")]
    pub x: Vec<f64>,
    #[prost(double, repeated, packed = "false", tag = "2")]
    pub y: Vec<f64>,
    #[prost(string, optional, tag = "3")]
    pub id: Option<String>,
}

#[derive(Clone, PartialEq, Message)]
pub struct CameraCalibration {
    #[prost(enumeration = "CameraNameProto", optional, tag = "1")]
    pub name: Option<i32>,
    /// [f_u, f_v, c_u, c_v, k1, k2, p1, p2, k3].
    #[prost(double, repeated, packed = "false", tag = "2")]
    pub intrinsic: Vec<f64>,
    /// camera → vehicle.
    #[prost(message, optional, tag = "3")]
    pub extrinsic: Option<Transform>,
    #[prost(int32, optional, tag = "4")]
    pub width: Option<i32>,
    #[prost(int32, optional, tag = "5")]
    pub height: Option<i32>,
    #[prost(int32, optional, tag = "6")]
    pub rolling_shutter_direction: Option<i32>,
}

#[derive(Clone, PartialEq, Message)]
pub struct LaserCalibration {
    #[prost(enumeration = "LaserNameProto", optional, tag = "1")]
    pub name: Option<i32>,
    /// Ascending (lowest beam first) when present.
    #[prost(double, repeated, packed = "false", tag = "2")]
    pub beam_inclinations: Vec<f64>,
    #[prost(double, optional, tag = "3")]
    pub beam_inclination_min: Option<f64>,
    #[prost(double, optional, tag = "4")]
    pub beam_inclination_max: Option<f64>,
    /// LiDAR → vehicle.
    #[prost(message, optional, tag = "5")]
    pub extrinsic: Option<Transform>,
}

#[derive(Clone, PartialEq, Message)]
pub struct ObjectCount {
    #[prost(enumeration = "LabelTypeProto", optional, tag = "1")]
    pub r#type: Option<i32>,
    #[prost(int32, optional, tag = "2")]
    pub count: Option<i32>,
}

#[derive(Clone, PartialEq, Message)]
pub struct Stats {
    #[prost(message, repeated, tag = "1")]
    pub laser_object_counts: Vec<ObjectCount>,
    #[prost(string, optional, tag = "2")]
    pub time_of_day: Option<String>,
    #[prost(string, optional, tag = "3")]
    pub location: Option<String>,
    #[prost(string, optional, tag = "4")]
    pub weather: Option<String>,
    #[prost(message, repeated, tag = "5")]
    pub camera_object_counts: Vec<ObjectCount>,
}

#[derive(Clone, PartialEq, Message)]
pub struct Context {
    #[prost(string, optional, tag = "1")]
    pub name: Option<String>,
    #[prost(message, repeated, tag = "2")]
    pub camera_calibrations: Vec<CameraCalibration>,
    #[prost(message, repeated, tag = "3")]
    pub laser_calibrations: Vec<LaserCalibration>,
    #[prost(message, optional, tag = "4")]
    pub stats: Option<Stats>,
}

#[derive(Clone, PartialEq, Message)]
pub struct InstanceIdToGlobalIdMapping {
    #[prost(int32, optional, tag = "1")]
    pub local_instance_id: Option<i32>,
    #[prost(int32, optional, tag = "2")]
    pub global_instance_id: Option<i32>,
    #[prost(bool, optional, tag = "3")]
    pub is_tracked: Option<bool>,
}

#[derive(Clone, PartialEq, Message)]
pub struct CameraSegmentationLabel {
    #[prost(int32, optional, tag = "1")]
    pub panoptic_label_divisor: Option<i32>,
    /// uint16 PNG: semantic_class × divisor + instance_id.
    #[prost(bytes = "vec", optional, tag = "2")]
    pub panoptic_label: Option<Vec<u8>>,
    #[prost(message, repeated, tag = "3")]
    pub instance_id_to_global_id_mapping: Vec<InstanceIdToGlobalIdMapping>,
    #[prost(string, optional, tag = "4")]
    pub sequence_id: Option<String>,
    /// uint8 PNG.
    #[prost(bytes = "vec", optional, tag = "5")]
    pub num_cameras_covered: Option<Vec<u8>>,
}

#[derive(Clone, PartialEq, Message)]
pub struct CameraImage {
    #[prost(enumeration = "CameraNameProto", optional, tag = "1")]
    pub name: Option<i32>,
    /// JPEG bytes.
    #[prost(bytes = "vec", optional, tag = "2")]
    pub image: Option<Vec<u8>>,
    /// vehicle → global at `pose_timestamp`.
    #[prost(message, optional, tag = "3")]
    pub pose: Option<Transform>,
    #[prost(message, optional, tag = "4")]
    pub velocity: Option<Velocity>,
    #[prost(double, optional, tag = "5")]
    pub pose_timestamp: Option<f64>,
    #[prost(double, optional, tag = "6")]
    pub shutter: Option<f64>,
    #[prost(double, optional, tag = "7")]
    pub camera_trigger_time: Option<f64>,
    #[prost(double, optional, tag = "8")]
    pub camera_readout_done_time: Option<f64>,
    #[prost(message, optional, tag = "10")]
    pub camera_segmentation_label: Option<CameraSegmentationLabel>,
}

#[derive(Clone, PartialEq, Message)]
pub struct RangeImage {
    /// zlib of a serialized [`MatrixFloat`] [H, W, 4].
    #[prost(bytes = "vec", optional, tag = "2")]
    pub range_image_compressed: Option<Vec<u8>>,
    /// zlib of a serialized [`MatrixInt32`] [H, W, 6].
    #[prost(bytes = "vec", optional, tag = "3")]
    pub camera_projection_compressed: Option<Vec<u8>>,
    /// zlib of a serialized [`MatrixFloat`] [H, W, 6]: roll, pitch, yaw, x, y, z.
    #[prost(bytes = "vec", optional, tag = "4")]
    pub range_image_pose_compressed: Option<Vec<u8>>,
    #[prost(bytes = "vec", optional, tag = "5")]
    pub range_image_flow_compressed: Option<Vec<u8>>,
    #[prost(bytes = "vec", optional, tag = "6")]
    pub segmentation_label_compressed: Option<Vec<u8>>,
    /// Deprecated uncompressed form; read when the compressed one is absent.
    #[prost(message, optional, tag = "1")]
    pub range_image: Option<MatrixFloat>,
}

#[derive(Clone, PartialEq, Message)]
pub struct Laser {
    #[prost(enumeration = "LaserNameProto", optional, tag = "1")]
    pub name: Option<i32>,
    #[prost(message, optional, tag = "2")]
    pub ri_return1: Option<RangeImage>,
    #[prost(message, optional, tag = "3")]
    pub ri_return2: Option<RangeImage>,
}

#[derive(Clone, PartialEq, Message)]
pub struct LabelBox {
    #[prost(double, optional, tag = "1")]
    pub center_x: Option<f64>,
    #[prost(double, optional, tag = "2")]
    pub center_y: Option<f64>,
    #[prost(double, optional, tag = "3")]
    pub center_z: Option<f64>,
    /// Note the numbering: width is 4, length is 5.
    #[prost(double, optional, tag = "4")]
    pub width: Option<f64>,
    #[prost(double, optional, tag = "5")]
    pub length: Option<f64>,
    #[prost(double, optional, tag = "6")]
    pub height: Option<f64>,
    #[prost(double, optional, tag = "7")]
    pub heading: Option<f64>,
}

#[derive(Clone, PartialEq, Message)]
pub struct LabelMetadata {
    #[prost(double, optional, tag = "1")]
    pub speed_x: Option<f64>,
    #[prost(double, optional, tag = "2")]
    pub speed_y: Option<f64>,
    #[prost(double, optional, tag = "5")]
    pub speed_z: Option<f64>,
    #[prost(double, optional, tag = "3")]
    pub accel_x: Option<f64>,
    #[prost(double, optional, tag = "4")]
    pub accel_y: Option<f64>,
    #[prost(double, optional, tag = "6")]
    pub accel_z: Option<f64>,
}

#[derive(Clone, PartialEq, Message)]
pub struct Association {
    #[prost(string, optional, tag = "1")]
    pub laser_object_id: Option<String>,
}

#[derive(Clone, PartialEq, Message)]
pub struct Label {
    #[prost(message, optional, tag = "1")]
    pub r#box: Option<LabelBox>,
    #[prost(message, optional, tag = "2")]
    pub metadata: Option<LabelMetadata>,
    #[prost(enumeration = "LabelTypeProto", optional, tag = "3")]
    pub r#type: Option<i32>,
    #[prost(string, optional, tag = "4")]
    pub id: Option<String>,
    #[prost(int32, optional, tag = "5")]
    pub detection_difficulty_level: Option<i32>,
    #[prost(int32, optional, tag = "6")]
    pub tracking_difficulty_level: Option<i32>,
    #[prost(int32, optional, tag = "7")]
    pub num_lidar_points_in_box: Option<i32>,
    #[prost(message, optional, tag = "10")]
    pub association: Option<Association>,
    #[prost(string, optional, tag = "11")]
    pub most_visible_camera_name: Option<String>,
    #[prost(message, optional, tag = "12")]
    pub camera_synced_box: Option<LabelBox>,
    #[prost(int32, optional, tag = "13")]
    pub num_top_lidar_points_in_box: Option<i32>,
}

#[derive(Clone, PartialEq, Message)]
pub struct CameraLabels {
    #[prost(enumeration = "CameraNameProto", optional, tag = "1")]
    pub name: Option<i32>,
    #[prost(message, repeated, tag = "2")]
    pub labels: Vec<Label>,
}

#[derive(Clone, PartialEq, Message)]
pub struct Frame {
    #[prost(message, optional, tag = "1")]
    pub context: Option<Context>,
    #[prost(int64, optional, tag = "2")]
    pub timestamp_micros: Option<i64>,
    /// vehicle → global.
    #[prost(message, optional, tag = "3")]
    pub pose: Option<Transform>,
    #[prost(message, repeated, tag = "4")]
    pub images: Vec<CameraImage>,
    #[prost(message, repeated, tag = "5")]
    pub lasers: Vec<Laser>,
    #[prost(message, repeated, tag = "6")]
    pub laser_labels: Vec<Label>,
    #[prost(message, repeated, tag = "7")]
    pub no_label_zones: Vec<Polygon2dProto>,
    #[prost(message, repeated, tag = "8")]
    pub camera_labels: Vec<CameraLabels>,
    #[prost(message, repeated, tag = "9")]
    pub projected_lidar_labels: Vec<CameraLabels>,
}
