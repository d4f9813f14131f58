//! Typed ring frames: a Waymo `Frame` message turned into checked, named, vehicle-frame data.

pub use crate::frame_error::FrameError;
use crate::lidar::{LidarCalibration, LidarScan};
use crate::names::{CameraName, LaserName, ObjectClass};
use crate::proto;
use ringaug_geometry::{Box3, Global, Point3, Rigid3, Vector3, Vehicle, WaymoCamera, WaymoCameraModel};
use std::collections::BTreeMap;

fn rigid<D: ringaug_geometry::Frame, S: ringaug_geometry::Frame>(
    t: Option<&proto::Transform>,
    what: &str,
) -> Result<Rigid3<D, S>, FrameError> {
    let t = t.ok_or_else(|| FrameError::Invalid(format!("missing transform {what}")))?;
    Rigid3::try_from_row_major(&t.transform)
        .map_err(|source| FrameError::Transform { what: what.to_string(), source })
}

/// Rolling-shutter timing and the ego pose of one image.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageTiming {
    /// `global_from_vehicle` at `pose_timestamp` (Waymo's `CameraImage.pose`).
    pub global_from_vehicle: Option<Rigid3<Global, Vehicle>>,
    /// Time of `pose` (s since the Unix epoch).
    pub pose_timestamp: Option<f64>,
    /// Exposure time per row or column (s).
    pub shutter: Option<f64>,
    /// Trigger time (s).
    pub camera_trigger_time: Option<f64>,
    /// Time the readout finished (s).
    pub camera_readout_done_time: Option<f64>,
    /// Ego linear velocity in the global frame (m/s).
    pub linear_velocity: Option<[f64; 3]>,
    /// Ego angular velocity in the global frame (rad/s).
    pub angular_velocity: Option<[f64; 3]>,
}

/// Waymo's panoptic label for one image (PVPS frames only).
#[derive(Clone, Debug, PartialEq)]
pub struct PanopticLabel {
    /// `semantic_class × divisor + instance_id`.
    pub divisor: i32,
    /// uint16 PNG bytes at image resolution.
    pub png: Vec<u8>,
    /// Sequence id within which global instance ids are valid.
    pub sequence_id: Option<String>,
}

/// One camera of the ring: calibration and image.
#[derive(Clone, Debug)]
pub struct CameraView {
    /// Which camera.
    pub name: CameraName,
    /// Intrinsics with distortion, size and extrinsic.
    pub model: WaymoCameraModel,
    /// `CameraCalibration.rolling_shutter_direction` as stored.
    pub rolling_shutter_direction: i32,
    /// The JPEG as stored (decoded on demand by [`crate::jpeg`]).
    pub jpeg: Vec<u8>,
    /// Pose and timing of this image.
    pub timing: ImageTiming,
    /// Panoptic segmentation, where the frame has it.
    pub panoptic: Option<PanopticLabel>,
}

impl CameraView {
    /// `camera_from_vehicle` that also removes the ego motion between the frame pose and this
    /// image's pose (Waymo's method B): `E⁻¹ · image_pose⁻¹ · frame_pose`. Falls back to the
    /// calibration alone (method A) when the image has no pose.
    pub fn camera_from_frame_vehicle(
        &self,
        frame_global_from_vehicle: &Rigid3<Global, Vehicle>,
    ) -> Rigid3<WaymoCamera, Vehicle> {
        let camera_from_vehicle = self.model.camera_from_vehicle();
        match &self.timing.global_from_vehicle {
            Some(image_pose) => {
                let image_vehicle_from_frame_vehicle: Rigid3<Vehicle, Vehicle> =
                    image_pose.inverse() * *frame_global_from_vehicle;
                camera_from_vehicle * image_vehicle_from_frame_vehicle
            }
            None => camera_from_vehicle,
        }
    }
}

/// A 3D label in the vehicle frame of the frame pose.
#[derive(Clone, Debug, PartialEq)]
pub struct Label3d {
    /// Tracking id, unique across the segment.
    pub id: String,
    /// Class.
    pub class: ObjectClass,
    /// The LiDAR-synced box.
    pub box3: Box3<Vehicle>,
    /// 1 or 2 (absent in the data means level 1).
    pub detection_difficulty: u8,
    /// 1 or 2.
    pub tracking_difficulty: u8,
    /// Points from all LiDARs inside the box, when given.
    pub num_lidar_points_in_box: Option<i32>,
    /// Points from the TOP LiDAR inside the box, when given.
    pub num_top_lidar_points_in_box: Option<i32>,
    /// Object velocity in the vehicle frame (m/s); missing components are 0.
    pub speed: Vector3<Vehicle>,
    /// Object acceleration in the vehicle frame (m/s²); missing components are 0.
    pub accel: Vector3<Vehicle>,
    /// The box moved to the time the most visible camera saw it (v1.3.1+).
    pub camera_synced_box: Option<Box3<Vehicle>>,
    /// The camera that sees the object best (v1.3.1+).
    pub most_visible_camera: Option<CameraName>,
}

/// An axis-aligned 2D box in pixels (camera labels and projected LiDAR labels).
#[derive(Clone, Debug, PartialEq)]
pub struct Label2d {
    /// Id; for projected labels `<laser id>_<CAMERA>`.
    pub id: String,
    /// Class.
    pub class: ObjectClass,
    /// Centre u (px).
    pub center_u: f64,
    /// Centre v (px).
    pub center_v: f64,
    /// Extent along u (px).
    pub size_u: f64,
    /// Extent along v (px).
    pub size_v: f64,
}

/// Segment-level conditions from `Context.stats`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Conditions {
    /// "Day", "Dawn/Dusk" or "Night".
    pub time_of_day: Option<String>,
    /// e.g. "location_sf".
    pub location: Option<String>,
    /// "sunny" or "rain".
    pub weather: Option<String>,
}

/// A decoded frame of the five-camera ring.
#[derive(Clone, Debug)]
pub struct RingFrame {
    /// Segment id (`Context.name`).
    pub segment: String,
    /// Start of the frame: time of the first TOP-LiDAR scan (µs since the Unix epoch).
    pub timestamp_micros: i64,
    /// `Frame.pose`: defines the vehicle frame of labels and points.
    pub global_from_vehicle: Rigid3<Global, Vehicle>,
    /// Cameras by name.
    pub cameras: BTreeMap<CameraName, CameraView>,
    /// LiDAR calibrations by name.
    pub lidar_calibrations: BTreeMap<LaserName, LidarCalibration>,
    /// LiDAR returns by name (absent or empty in camera-only data).
    pub lidar_scans: BTreeMap<LaserName, LidarScan>,
    /// 3D labels.
    pub labels: Vec<Label3d>,
    /// Waymo's projections of the 3D labels into each camera.
    pub projected_labels: BTreeMap<CameraName, Vec<Label2d>>,
    /// Native 2D camera labels.
    pub camera_labels: BTreeMap<CameraName, Vec<Label2d>>,
    /// Time of day, location, weather.
    pub conditions: Conditions,
    /// No-label zones: polygons (x, y) in the global frame.
    pub no_label_zones: Vec<Vec<[f64; 2]>>,
}

impl RingFrame {
    /// Decode a serialized `Frame` record payload.
    pub fn decode(payload: &[u8]) -> Result<Self, FrameError> {
        let message = <proto::Frame as prost::Message>::decode(payload)?;
        Self::from_proto(message)
    }

    /// Check and convert a `Frame` message.
    pub fn from_proto(frame: proto::Frame) -> Result<Self, FrameError> {
        let context = frame.context.ok_or(FrameError::Missing("Frame.context"))?;
        let segment = context.name.clone().ok_or(FrameError::Missing("Context.name"))?;
        let timestamp_micros = frame.timestamp_micros.ok_or(FrameError::Missing("Frame.timestamp_micros"))?;
        let global_from_vehicle = rigid(frame.pose.as_ref(), "Frame.pose")?;
        let cameras = cameras(&context, frame.images)?;
        let lidar_calibrations = crate::lidar::calibrations(&context.laser_calibrations)?;
        let lidar_scans = crate::lidar::scans(frame.lasers)?;
        let labels = frame.laser_labels.iter().map(label_3d).collect::<Result<Vec<_>, _>>()?;
        let stats = context.stats.unwrap_or_default();
        Ok(Self {
            segment,
            timestamp_micros,
            global_from_vehicle,
            cameras,
            lidar_calibrations,
            lidar_scans,
            labels,
            projected_labels: labels_2d(&frame.projected_lidar_labels)?,
            camera_labels: labels_2d(&frame.camera_labels)?,
            conditions: Conditions {
                time_of_day: stats.time_of_day,
                location: stats.location,
                weather: stats.weather,
            },
            no_label_zones: frame
                .no_label_zones
                .iter()
                .map(|p| p.x.iter().zip(&p.y).map(|(x, y)| [*x, *y]).collect())
                .collect(),
        })
    }

    /// The camera, if the frame has it.
    pub fn camera(&self, name: CameraName) -> Option<&CameraView> {
        self.cameras.get(&name)
    }

    /// Labels of one class.
    pub fn count_class(&self, class: ObjectClass) -> usize {
        self.labels.iter().filter(|l| l.class == class).count()
    }
}

fn cameras(
    context: &proto::Context,
    images: Vec<proto::CameraImage>,
) -> Result<BTreeMap<CameraName, CameraView>, FrameError> {
    let mut calibrations = BTreeMap::new();
    for cal in &context.camera_calibrations {
        let raw = cal.name.unwrap_or(0);
        let Some(name) = CameraName::from_proto(raw) else {
            return Err(FrameError::Invalid(format!("camera calibration with unknown camera name {raw}")));
        };
        let extrinsic = rigid(cal.extrinsic.as_ref(), &format!("extrinsic of camera {name}"))?;
        let model = WaymoCameraModel::new(
            &cal.intrinsic,
            extrinsic,
            i64::from(cal.width.unwrap_or(0)),
            i64::from(cal.height.unwrap_or(0)),
        )
        .map_err(|source| FrameError::Camera { camera: name.to_string(), source })?;
        if calibrations.insert(name, (model, cal.rolling_shutter_direction.unwrap_or(0))).is_some() {
            return Err(FrameError::Duplicate(format!("calibration of camera {name}")));
        }
    }
    let mut out = BTreeMap::new();
    for image in images {
        let raw = image.name.unwrap_or(0);
        let Some(name) = CameraName::from_proto(raw) else {
            return Err(FrameError::Invalid(format!("image with unknown camera name {raw}")));
        };
        let Some(&(model, rolling_shutter_direction)) = calibrations.get(&name) else {
            return Err(FrameError::Invalid(format!("image of camera {name} has no calibration")));
        };
        let global_from_vehicle = match &image.pose {
            Some(t) => Some(rigid(Some(t), &format!("pose of image {name}"))?),
            None => None,
        };
        let velocity = image.velocity.as_ref();
        let timing = ImageTiming {
            global_from_vehicle,
            pose_timestamp: image.pose_timestamp,
            shutter: image.shutter,
            camera_trigger_time: image.camera_trigger_time,
            camera_readout_done_time: image.camera_readout_done_time,
            linear_velocity: velocity.map(|v| [v.v_x, v.v_y, v.v_z].map(|c| f64::from(c.unwrap_or(0.0)))),
            angular_velocity: velocity.map(|v| [v.w_x, v.w_y, v.w_z].map(|c| c.unwrap_or(0.0))),
        };
        let panoptic = image.camera_segmentation_label.and_then(|s| {
            Some(PanopticLabel {
                divisor: s.panoptic_label_divisor.unwrap_or(1000),
                png: s.panoptic_label?,
                sequence_id: s.sequence_id,
            })
        });
        let view = CameraView {
            name,
            model,
            rolling_shutter_direction,
            jpeg: image.image.unwrap_or_default(),
            timing,
            panoptic,
        };
        if out.insert(name, view).is_some() {
            return Err(FrameError::Duplicate(format!("image of camera {name}")));
        }
    }
    Ok(out)
}

fn label_box(b: &proto::LabelBox, id: &str) -> Result<Box3<Vehicle>, FrameError> {
    let b3 = Box3 {
        center: Point3::new(b.center_x.unwrap_or(0.0), b.center_y.unwrap_or(0.0), b.center_z.unwrap_or(0.0)),
        length: b.length.unwrap_or(0.0),
        width: b.width.unwrap_or(0.0),
        height: b.height.unwrap_or(0.0),
        heading: b.heading.unwrap_or(0.0),
    };
    if !b3.is_valid() {
        return Err(FrameError::Invalid(format!(
            "label {id}: box has non-finite or negative values: {b3:?}"
        )));
    }
    Ok(b3)
}

fn difficulty(raw: Option<i32>) -> u8 {
    if raw == Some(2) { 2 } else { 1 }
}

fn label_3d(l: &proto::Label) -> Result<Label3d, FrameError> {
    let id = l.id.clone().unwrap_or_default();
    let b = l.r#box.as_ref().ok_or_else(|| FrameError::Invalid(format!("label {id}: no box")))?;
    let m = l.metadata.clone().unwrap_or_default();
    Ok(Label3d {
        class: ObjectClass::from_proto(l.r#type.unwrap_or(0)),
        box3: label_box(b, &id)?,
        detection_difficulty: difficulty(l.detection_difficulty_level),
        tracking_difficulty: difficulty(l.tracking_difficulty_level),
        num_lidar_points_in_box: l.num_lidar_points_in_box,
        num_top_lidar_points_in_box: l.num_top_lidar_points_in_box,
        speed: Vector3::new(m.speed_x.unwrap_or(0.0), m.speed_y.unwrap_or(0.0), m.speed_z.unwrap_or(0.0)),
        accel: Vector3::new(m.accel_x.unwrap_or(0.0), m.accel_y.unwrap_or(0.0), m.accel_z.unwrap_or(0.0)),
        camera_synced_box: match &l.camera_synced_box {
            Some(b) => Some(label_box(b, &id)?),
            None => None,
        },
        most_visible_camera: l.most_visible_camera_name.as_deref().and_then(CameraName::parse),
        id,
    })
}

fn labels_2d(groups: &[proto::CameraLabels]) -> Result<BTreeMap<CameraName, Vec<Label2d>>, FrameError> {
    let mut out: BTreeMap<CameraName, Vec<Label2d>> = BTreeMap::new();
    for group in groups {
        let raw = group.name.unwrap_or(0);
        let name = CameraName::from_proto(raw)
            .ok_or_else(|| FrameError::Invalid(format!("camera labels with unknown camera name {raw}")))?;
        let entry = out.entry(name).or_default();
        for l in &group.labels {
            let b = l.r#box.clone().unwrap_or_default();
            entry.push(Label2d {
                id: l.id.clone().unwrap_or_default(),
                class: ObjectClass::from_proto(l.r#type.unwrap_or(0)),
                center_u: b.center_x.unwrap_or(0.0),
                center_v: b.center_y.unwrap_or(0.0),
                size_u: b.length.unwrap_or(0.0),
                size_v: b.width.unwrap_or(0.0),
            });
        }
    }
    Ok(out)
}

/// The boxes of the movable labels ([`ObjectClass::is_movable`]) with valid geometry.
pub fn movable_boxes(labels: &[Label3d]) -> Vec<Box3<Vehicle>> {
    labels.iter().filter(|l| l.class.is_movable() && l.box3.is_valid()).map(|l| l.box3).collect()
}
