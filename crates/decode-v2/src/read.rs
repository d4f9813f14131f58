//! Reading a v2 dataset root into ring frames.
//!
//! The frames of a segment are the timestamps of its `vehicle_pose` file, in ascending order.
//! The per-segment components (calibrations) and the small per-frame ones (boxes, stats) are
//! read whole; the large ones (`camera_image`, `camera_segmentation`, `lidar`, `lidar_pose`,
//! `lidar_camera_projection`) are streamed: a first pass reads only their key columns (which
//! file row holds which frame), then their data columns are decoded batch by batch as the frames
//! are assembled, so a frame is handed out once every row of it has been read and memory holds
//! about one frame when the files are in frame order (as Waymo writes them). Files in any other
//! order are still read correctly, holding the rows read ahead until their frame comes.
//!
//! A frame is assembled as the v1 `Frame` message Waymo's compat mapping
//! (`v2/perception/compat_v1`) makes of it, then checked and converted by the same
//! [`RingFrame::from_proto`] the v1 reader uses; the LiDAR returns, which v2 stores
//! decompressed, go into the ring frame as plain matrices (never re-compressed).

use crate::error::V2Error;
use crate::schema::{
    BOX2, BOX3, CAMERA, CAMERA_OBJECT, Component, INTRINSIC, LASER, LASER_OBJECT, SEGMENT, SYNCED_BOX3,
    TIMESTAMP,
};
use crate::table::{Batches, Col, Rows, Table};
use crate::value::Value;
use ringaug_decode::lidar::{LidarScan, Matrix, Packed, ReturnImages};
use ringaug_decode::{CameraName, LaserName, RingFrame, proto};
use ringaug_geometry::{Global, Rigid3, Vehicle};
use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A frame's timestamp (µs) and its `global_from_vehicle`.
pub type FramePose = (i64, Rigid3<Global, Vehicle>);

/// Both returns of one LiDAR, by name.
type TwoReturns<T> = (LaserName, [Option<Matrix<T>>; 2]);

/// A camera-synced box by (timestamp, object id): the most visible camera and the box.
type SyncedBoxes = HashMap<(i64, String), (String, proto::LabelBox)>;

/// A v2 dataset root: `<root>/<component>/<segment>.parquet`.
#[derive(Clone, Debug)]
pub struct Dataset {
    root: PathBuf,
    segments: Vec<String>,
}

impl Dataset {
    /// Whether `path` is a folder holding at least one component folder with a Parquet file.
    pub fn looks_like_root(path: &Path) -> bool {
        Component::ALL.iter().any(|c| !parquet_stems(&path.join(c.tag())).is_empty())
    }

    /// Open a root and list its segments (every `<segment>.parquet` of any component, sorted).
    pub fn open(root: &Path) -> Result<Self, V2Error> {
        if !root.is_dir() || !Self::looks_like_root(root) {
            return Err(V2Error::NotARoot { path: root.to_owned() });
        }
        let segments: BTreeSet<String> =
            Component::ALL.iter().flat_map(|c| parquet_stems(&root.join(c.tag()))).collect();
        Ok(Dataset { root: root.to_owned(), segments: segments.into_iter().collect() })
    }

    /// The segments, sorted by name.
    pub fn segments(&self) -> &[String] {
        &self.segments
    }

    /// The root folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// Where component `c` of `segment` lives.
    pub fn path(&self, c: Component, segment: &str) -> PathBuf {
        component_path(&self.root, c, segment)
    }

    /// The `vehicle_pose` component of one segment alone: `global_from_vehicle` per frame, in
    /// timestamp order (what defines the segment's frames).
    pub fn vehicle_poses(&self, segment: &str) -> Result<Vec<FramePose>, V2Error> {
        let c = Component::VehiclePose;
        let path = self.path(c, segment);
        if !path.is_file() {
            return Err(V2Error::MissingComponent { segment: segment.to_owned(), component: c, path });
        }
        let poses = vehicle_poses(&Table::open(&path, c)?, &Check { segment, frames: None })?;
        poses
            .into_iter()
            .map(|(ts, t)| {
                let pose = Rigid3::try_from_row_major(&t.transform).map_err(|source| V2Error::Frame {
                    segment: segment.to_owned(),
                    timestamp_micros: ts,
                    source: ringaug_decode::FrameError::Transform { what: "vehicle pose".into(), source },
                })?;
                Ok((ts, pose))
            })
            .collect()
    }

    /// The frames of one segment, in timestamp order.
    pub fn frames(&self, segment: &str) -> Result<SegmentFrames, V2Error> {
        SegmentFrames::open(&self.root, segment)
    }
}

fn component_path(root: &Path, c: Component, segment: &str) -> PathBuf {
    root.join(c.tag()).join(format!("{segment}.parquet"))
}

fn parquet_stems(dir: &Path) -> Vec<String> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut out: Vec<String> = entries
        .filter_map(Result::ok)
        .filter_map(|e| {
            let name = e.file_name().into_string().ok()?;
            let stem = name.strip_suffix(".parquet")?;
            (!stem.is_empty() && !stem.starts_with('.')).then(|| stem.to_owned())
        })
        .collect();
    out.sort();
    out
}

/// Components a segment must have; without the others it still builds (without labels, LiDAR,
/// panoptic masks or stats), and [`SegmentFrames::missing`] says which.
pub const REQUIRED: [Component; 3] =
    [Component::VehiclePose, Component::CameraCalibration, Component::CameraImage];

/// The frames of one segment, assembled one at a time.
pub struct SegmentFrames {
    segment: String,
    context: proto::Context,
    frames: Vec<(i64, proto::Transform)>,
    next: usize,
    per_frame: PerFrame,
    images: Streamed<(i32, proto::CameraImage)>,
    segmentation: Option<Streamed<(i32, proto::CameraSegmentationLabel)>>,
    lidar: Option<Streamed<TwoReturns<f32>>>,
    lidar_pose: Option<Streamed<(LaserName, Matrix<f32>)>>,
    projection: Option<Streamed<TwoReturns<i32>>>,
    missing: Vec<Component>,
    failed: bool,
}

/// The small per-frame components, read whole, by frame.
#[derive(Default)]
struct PerFrame {
    stats: HashMap<i64, proto::Stats>,
    laser_labels: HashMap<i64, Vec<proto::Label>>,
    camera_labels: HashMap<i64, Vec<(i32, proto::Label)>>,
    projected_labels: HashMap<i64, Vec<(i32, proto::Label)>>,
}

impl SegmentFrames {
    /// The frames of `segment` under the v2 root `root` (without listing the root's segments,
    /// as [`Dataset::open`] does).
    pub fn open(root: &Path, segment: &str) -> Result<Self, V2Error> {
        let path = |c: Component| component_path(root, c, segment);
        let present = |c: Component| path(c).is_file();
        let open = |c: Component| Table::open(&path(c), c);
        for c in REQUIRED {
            if !present(c) {
                return Err(V2Error::MissingComponent {
                    segment: segment.to_owned(),
                    component: c,
                    path: path(c),
                });
            }
        }
        let has_lidar = present(Component::Lidar);
        for c in [Component::LidarCalibration, Component::LidarPose] {
            if has_lidar && !present(c) {
                return Err(V2Error::MissingComponent {
                    segment: segment.to_owned(),
                    component: c,
                    path: path(c),
                });
            }
        }
        let missing: Vec<Component> = Component::ALL.into_iter().filter(|c| !present(*c)).collect();
        let check = Check { segment, frames: None };
        let frames = vehicle_poses(&open(Component::VehiclePose)?, &check)?;
        let frame_set: BTreeSet<i64> = frames.iter().map(|(t, _)| *t).collect();
        let check = Check { segment, frames: Some(&frame_set) };
        let mut context = proto::Context {
            name: Some(segment.to_owned()),
            camera_calibrations: camera_calibrations(&open(Component::CameraCalibration)?, &check)?,
            ..Default::default()
        };
        if present(Component::LidarCalibration) {
            context.laser_calibrations = laser_calibrations(&open(Component::LidarCalibration)?, &check)?;
        }
        let optional = |c: Component| if present(c) { open(c).map(Some) } else { Ok(None) };
        let per_frame = PerFrame {
            stats: match optional(Component::Stats)? {
                Some(t) => stats(&t, &check)?,
                None => HashMap::new(),
            },
            laser_labels: match optional(Component::LidarBox)? {
                Some(t) => laser_labels(&t, optional(Component::LidarCameraSyncedBox)?.as_ref(), &check)?,
                None => HashMap::new(),
            },
            camera_labels: match optional(Component::CameraBox)? {
                Some(t) => boxes_2d(&t, &check, false)?,
                None => HashMap::new(),
            },
            projected_labels: match optional(Component::ProjectedLidarBox)? {
                Some(t) => boxes_2d(&t, &check, true)?,
                None => HashMap::new(),
            },
        };
        let images =
            Streamed::open(open(Component::CameraImage)?, &check, &[CAMERA], image_cols(), camera_image)?;
        let segmentation = stream(
            optional(Component::CameraSegmentation)?,
            &check,
            &[CAMERA],
            segmentation_cols(),
            segmentation_row,
        )?;
        let lidar = stream(
            optional(Component::Lidar)?,
            &check,
            &[LASER],
            two_returns_cols(Component::Lidar),
            lidar_row,
        )?;
        let lidar_pose = stream(optional(Component::LidarPose)?, &check, &[LASER], pose_cols(), pose_row)?;
        let projection = stream(
            optional(Component::LidarCameraProjection)?,
            &check,
            &[LASER],
            two_returns_cols(Component::LidarCameraProjection),
            projection_row,
        )?;
        Ok(SegmentFrames {
            segment: segment.to_owned(),
            context,
            frames,
            next: 0,
            per_frame,
            images,
            segmentation,
            lidar,
            lidar_pose,
            projection,
            missing,
            failed: false,
        })
    }

    /// The segment.
    pub fn segment(&self) -> &str {
        &self.segment
    }

    /// How many frames the segment has (rows of `vehicle_pose`).
    pub fn frame_count(&self) -> usize {
        self.frames.len()
    }

    /// The components this segment lacks (none of them required).
    pub fn missing(&self) -> &[Component] {
        &self.missing
    }

    fn mismatch(&self, timestamp_micros: i64, message: String) -> V2Error {
        V2Error::Mismatch { segment: self.segment.clone(), timestamp_micros, message }
    }

    fn assemble(&mut self, index: usize) -> Result<RingFrame, V2Error> {
        let (ts, pose) = self.frames[index].clone();
        let mut images = self.images.take(ts)?;
        if images.is_empty() {
            return Err(self.mismatch(ts, "no camera_image rows for this frame".into()));
        }
        if let Some(s) = &mut self.segmentation {
            let mut labels: HashMap<i32, proto::CameraSegmentationLabel> = s.take(ts)?.into_iter().collect();
            for (camera, image) in &mut images {
                image.camera_segmentation_label = labels.remove(camera);
            }
            if let Some(camera) = labels.keys().min() {
                return Err(self.mismatch(
                    ts,
                    format!("camera_segmentation row for camera {camera}, which has no image"),
                ));
            }
        }
        let group = |labels: Vec<(i32, proto::Label)>| {
            let mut by_camera: BTreeMap<i32, Vec<proto::Label>> = BTreeMap::new();
            for (camera, label) in labels {
                by_camera.entry(camera).or_default().push(label);
            }
            by_camera
                .into_iter()
                .map(|(name, labels)| proto::CameraLabels { name: Some(name), labels })
                .collect()
        };
        let mut context = self.context.clone();
        context.stats = self.per_frame.stats.remove(&ts);
        let frame = proto::Frame {
            context: Some(context),
            timestamp_micros: Some(ts),
            pose: Some(pose),
            images: images.into_iter().map(|(_, image)| image).collect(),
            laser_labels: self.per_frame.laser_labels.remove(&ts).unwrap_or_default(),
            camera_labels: group(self.per_frame.camera_labels.remove(&ts).unwrap_or_default()),
            projected_lidar_labels: group(self.per_frame.projected_labels.remove(&ts).unwrap_or_default()),
            ..Default::default()
        };
        let mut ring = RingFrame::from_proto(frame).map_err(|source| V2Error::Frame {
            segment: self.segment.clone(),
            timestamp_micros: ts,
            source,
        })?;
        ring.lidar_scans = self.lidar_scans(ts)?;
        Ok(ring)
    }

    fn lidar_scans(&mut self, ts: i64) -> Result<BTreeMap<LaserName, LidarScan>, V2Error> {
        let Some(lidar) = &mut self.lidar else { return Ok(BTreeMap::new()) };
        let mut poses: HashMap<LaserName, Matrix<f32>> = match &mut self.lidar_pose {
            Some(p) => p.take(ts)?.into_iter().collect(),
            None => HashMap::new(),
        };
        let mut projections: HashMap<LaserName, [Option<Matrix<i32>>; 2]> = match &mut self.projection {
            Some(p) => p.take(ts)?.into_iter().collect(),
            None => HashMap::new(),
        };
        let mut out = BTreeMap::new();
        for (name, [r1, r2]) in lidar.take(ts)? {
            let [p1, p2] = projections.remove(&name).unwrap_or([None, None]);
            let images =
                |range: Option<Matrix<f32>>, projection: Option<Matrix<i32>>, pose: Option<Matrix<f32>>| {
                    range.map(|r| ReturnImages {
                        range_image: Packed::Plain(r),
                        camera_projection: projection.map(Packed::Plain),
                        pose: pose.map(Packed::Plain),
                    })
                };
            let returns = [images(r1, p1, poses.remove(&name)), images(r2, p2, None)];
            if out.insert(name, LidarScan { name, returns }).is_some() {
                return Err(self.mismatch(ts, format!("two lidar rows for laser {name}")));
            }
        }
        let orphan = poses.keys().chain(projections.keys()).min().copied();
        if let Some(name) = orphan {
            return Err(self.mismatch(
                ts,
                format!(
                    "lidar_pose or lidar_camera_projection rows for laser {name}, which has no lidar row"
                ),
            ));
        }
        Ok(out)
    }
}

impl Iterator for SegmentFrames {
    type Item = Result<RingFrame, V2Error>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed || self.next >= self.frames.len() {
            return None;
        }
        let index = self.next;
        self.next += 1;
        let out = self.assemble(index);
        // A damaged stream cannot be resynchronised: stop after its first error.
        self.failed = out.is_err();
        Some(out)
    }
}

/// What every row must agree with: the segment, and (for per-frame components) the frames.
struct Check<'a> {
    segment: &'a str,
    frames: Option<&'a BTreeSet<i64>>,
}

impl Check<'_> {
    fn segment(&self, rows: &Rows<'_>, i: usize) -> Result<(), V2Error> {
        let s: String = rows.need(SEGMENT, i, Value::str)?;
        if s != self.segment {
            return Err(rows.error(i, format!("segment `{s}` in the file of segment `{}`", self.segment)));
        }
        Ok(())
    }

    fn timestamp(&self, rows: &Rows<'_>, i: usize) -> Result<i64, V2Error> {
        self.segment(rows, i)?;
        let ts: i64 = rows.need(TIMESTAMP, i, |v| v.int())?;
        if let Some(frames) = self.frames
            && !frames.contains(&ts)
        {
            return Err(rows.error(i, format!("timestamp {ts} is not a frame of vehicle_pose")));
        }
        Ok(ts)
    }
}

fn transform(rows: &Rows<'_>, name: &str, i: usize) -> Result<Option<proto::Transform>, V2Error> {
    let values = rows.with(name, i, Value::f64s)?;
    match values {
        None => Ok(None),
        Some(v) if v.len() == 16 => Ok(Some(proto::Transform { transform: v })),
        Some(v) => Err(rows.error(i, format!("`{name}` holds {} values, not 16", v.len()))),
    }
}

fn vehicle_poses(table: &Arc<Table>, check: &Check<'_>) -> Result<Vec<(i64, proto::Transform)>, V2Error> {
    let c = Component::VehiclePose;
    let column = c.column("world_from_vehicle.transform");
    let cols = [Col::key(SEGMENT), Col::key(TIMESTAMP), Col::data(c, "world_from_vehicle.transform")];
    let rows = table.batches(&cols, 1024)?.collect(|rows, i| {
        let ts = check.timestamp(rows, i)?;
        let pose =
            transform(rows, &column, i)?.ok_or_else(|| rows.error(i, format!("`{column}` is null")))?;
        Ok((ts, pose, rows.file_row(i)))
    })?;
    let mut seen = BTreeMap::new();
    for (ts, pose, row) in rows {
        if seen.insert(ts, pose).is_some() {
            return Err(table.row_error(row, format!("a second pose for timestamp {ts}")));
        }
    }
    if seen.is_empty() {
        return Err(table.row_error(0, "no rows: a segment needs at least one frame"));
    }
    Ok(seen.into_iter().collect())
}

fn camera_calibrations(
    table: &Arc<Table>,
    check: &Check<'_>,
) -> Result<Vec<proto::CameraCalibration>, V2Error> {
    let c = Component::CameraCalibration;
    let mut cols = vec![Col::key(SEGMENT), Col::key(CAMERA)];
    cols.extend(INTRINSIC.iter().map(|f| Col::data(c, f)));
    cols.extend(["extrinsic.transform", "width", "height"].map(|f| Col::data(c, f)));
    cols.push(Col::optional(c, "rolling_shutter_direction"));
    table.batches(&cols, 64)?.collect(|rows, i| {
        check.segment(rows, i)?;
        let mut intrinsic = Vec::with_capacity(9);
        for f in INTRINSIC {
            intrinsic.push(rows.need(&c.column(f), i, |v| v.f64())?);
        }
        Ok(proto::CameraCalibration {
            name: Some(rows.need(CAMERA, i, |v| v.i32())?),
            intrinsic,
            extrinsic: transform(rows, &c.column("extrinsic.transform"), i)?,
            width: rows.with(&c.column("width"), i, |v| v.i32())?,
            height: rows.with(&c.column("height"), i, |v| v.i32())?,
            rolling_shutter_direction: rows.with(&c.column("rolling_shutter_direction"), i, |v| v.i32())?,
        })
    })
}

fn laser_calibrations(
    table: &Arc<Table>,
    check: &Check<'_>,
) -> Result<Vec<proto::LaserCalibration>, V2Error> {
    let c = Component::LidarCalibration;
    let mut cols = vec![Col::key(SEGMENT), Col::key(LASER)];
    cols.extend(
        ["extrinsic.transform", "beam_inclination.min", "beam_inclination.max"].map(|f| Col::data(c, f)),
    );
    cols.push(Col::optional(c, "beam_inclination.values"));
    table.batches(&cols, 64)?.collect(|rows, i| {
        check.segment(rows, i)?;
        Ok(proto::LaserCalibration {
            name: Some(rows.need(LASER, i, |v| v.i32())?),
            beam_inclinations: rows
                .with(&c.column("beam_inclination.values"), i, Value::f64s)?
                .unwrap_or_default(),
            beam_inclination_min: rows.with(&c.column("beam_inclination.min"), i, |v| v.f64())?,
            beam_inclination_max: rows.with(&c.column("beam_inclination.max"), i, |v| v.f64())?,
            extrinsic: transform(rows, &c.column("extrinsic.transform"), i)?,
        })
    })
}

fn stats(table: &Arc<Table>, check: &Check<'_>) -> Result<HashMap<i64, proto::Stats>, V2Error> {
    let c = Component::Stats;
    let mut cols = vec![Col::key(SEGMENT), Col::key(TIMESTAMP)];
    cols.extend(["time_of_day", "location", "weather"].map(|f| Col::optional(c, f)));
    for group in ["lidar_object_counts", "camera_object_counts"] {
        cols.extend(["types", "counts"].map(|f| Col::optional(c, &format!("{group}.{f}"))));
    }
    let counts = |rows: &Rows<'_>, i: usize, group: &str| -> Result<Vec<proto::ObjectCount>, V2Error> {
        let types = rows.with(&c.column(&format!("{group}.types")), i, Value::ints)?.unwrap_or_default();
        let counts = rows.with(&c.column(&format!("{group}.counts")), i, Value::ints)?.unwrap_or_default();
        if types.len() != counts.len() {
            return Err(rows.error(i, format!("{group}: {} types but {} counts", types.len(), counts.len())));
        }
        let to_i32 =
            |v: i64| i32::try_from(v).map_err(|_| rows.error(i, format!("{group}: {v} is out of range")));
        types
            .into_iter()
            .zip(counts)
            .map(|(t, n)| Ok(proto::ObjectCount { r#type: Some(to_i32(t)?), count: Some(to_i32(n)?) }))
            .collect()
    };
    let rows = table.batches(&cols, 1024)?.collect(|rows, i| {
        let ts = check.timestamp(rows, i)?;
        let stats = proto::Stats {
            time_of_day: rows.with(&c.column("time_of_day"), i, Value::str)?,
            location: rows.with(&c.column("location"), i, Value::str)?,
            weather: rows.with(&c.column("weather"), i, Value::str)?,
            laser_object_counts: counts(rows, i, "lidar_object_counts")?,
            camera_object_counts: counts(rows, i, "camera_object_counts")?,
        };
        Ok((ts, stats, rows.file_row(i)))
    })?;
    let mut out = HashMap::new();
    for (ts, s, row) in rows {
        if out.insert(ts, s).is_some() {
            return Err(table.row_error(row, format!("a second stats row for timestamp {ts}")));
        }
    }
    Ok(out)
}

fn box3(rows: &Rows<'_>, c: Component, fields: &[&str; 7], i: usize) -> Result<proto::LabelBox, V2Error> {
    let mut v = [0.0f64; 7];
    for (slot, f) in v.iter_mut().zip(fields) {
        *slot = rows.need(&c.column(f), i, |v| v.f64())?;
    }
    Ok(proto::LabelBox {
        center_x: Some(v[0]),
        center_y: Some(v[1]),
        center_z: Some(v[2]),
        length: Some(v[3]),
        width: Some(v[4]),
        height: Some(v[5]),
        heading: Some(v[6]),
    })
}

fn laser_labels(
    table: &Arc<Table>,
    synced: Option<&Arc<Table>>,
    check: &Check<'_>,
) -> Result<HashMap<i64, Vec<proto::Label>>, V2Error> {
    let c = Component::LidarBox;
    let mut cols = vec![Col::key(SEGMENT), Col::key(TIMESTAMP), Col::key(LASER_OBJECT), Col::data(c, "type")];
    cols.extend(BOX3.iter().map(|f| Col::data(c, f)));
    for f in ["num_lidar_points_in_box", "num_top_lidar_points_in_box"] {
        cols.push(Col::optional(c, f));
    }
    for v in ["speed", "acceleration"] {
        cols.extend(["x", "y", "z"].map(|a| Col::optional(c, &format!("{v}.{a}"))));
    }
    cols.extend(["difficulty_level.detection", "difficulty_level.tracking"].map(|f| Col::optional(c, f)));
    let mut synced_boxes = match synced {
        Some(t) => synced_boxes(t, check)?,
        None => HashMap::new(),
    };
    let rows = table.batches(&cols, 1024)?.collect(|rows, i| {
        let ts = check.timestamp(rows, i)?;
        let id: String = rows.need(LASER_OBJECT, i, Value::str)?;
        let vector = |name: &str| -> Result<[Option<f64>; 3], V2Error> {
            let mut out = [None; 3];
            for (slot, a) in out.iter_mut().zip(["x", "y", "z"]) {
                *slot = rows.with(&c.column(&format!("{name}.{a}")), i, |v| v.f64())?;
            }
            Ok(out)
        };
        let (speed, accel) = (vector("speed")?, vector("acceleration")?);
        let metadata = (speed.iter().chain(&accel).any(Option::is_some)).then_some(proto::LabelMetadata {
            speed_x: speed[0],
            speed_y: speed[1],
            speed_z: speed[2],
            accel_x: accel[0],
            accel_y: accel[1],
            accel_z: accel[2],
        });
        let (most_visible, synced_box) = match synced_boxes.remove(&(ts, id.clone())) {
            Some((camera, b)) => (Some(camera), Some(b)),
            None => (None, None),
        };
        let points = |f: &str| rows.with(&c.column(f), i, |v| v.i32());
        let label = proto::Label {
            r#box: Some(box3(rows, c, &BOX3, i)?),
            metadata,
            r#type: Some(rows.need(&c.column("type"), i, |v| v.i32())?),
            detection_difficulty_level: rows.with(&c.column("difficulty_level.detection"), i, |v| v.i32())?,
            tracking_difficulty_level: rows.with(&c.column("difficulty_level.tracking"), i, |v| v.i32())?,
            num_lidar_points_in_box: points("num_lidar_points_in_box")?,
            num_top_lidar_points_in_box: points("num_top_lidar_points_in_box")?,
            most_visible_camera_name: most_visible,
            camera_synced_box: synced_box,
            id: Some(id),
            association: None,
        };
        Ok((ts, label))
    })?;
    if let Some(((ts, id), _)) = synced_boxes.iter().min_by_key(|(k, _)| (*k).clone()) {
        return Err(V2Error::Mismatch {
            segment: check.segment.to_owned(),
            timestamp_micros: *ts,
            message: format!("lidar_camera_synced_box row for object {id}, which has no lidar_box row"),
        });
    }
    let mut out: HashMap<i64, Vec<proto::Label>> = HashMap::new();
    for (ts, label) in rows {
        out.entry(ts).or_default().push(label);
    }
    Ok(out)
}

fn synced_boxes(table: &Arc<Table>, check: &Check<'_>) -> Result<SyncedBoxes, V2Error> {
    let c = Component::LidarCameraSyncedBox;
    let mut cols = vec![Col::key(SEGMENT), Col::key(TIMESTAMP), Col::key(LASER_OBJECT)];
    cols.push(Col::data(c, "most_visible_camera_name"));
    cols.extend(SYNCED_BOX3.iter().map(|f| Col::data(c, f)));
    let rows = table.batches(&cols, 1024)?.collect(|rows, i| {
        let ts = check.timestamp(rows, i)?;
        let id: String = rows.need(LASER_OBJECT, i, Value::str)?;
        let raw = rows.need(&c.column("most_visible_camera_name"), i, |v| v.i32())?;
        let camera = CameraName::from_proto(raw)
            .ok_or_else(|| rows.error(i, format!("most_visible_camera_name {raw} is not a ring camera")))?;
        Ok(((ts, id), (camera.as_str().to_owned(), box3(rows, c, &SYNCED_BOX3, i)?), rows.file_row(i)))
    })?;
    let mut out = HashMap::new();
    for (key, value, row) in rows {
        if out.insert(key.clone(), value).is_some() {
            return Err(
                table.row_error(row, format!("a second synced box for object {} at {}", key.1, key.0))
            );
        }
    }
    Ok(out)
}

/// `camera_box` (native labels, id = camera_object_id) or `projected_lidar_box` (id =
/// `<laser_object_id>_<CAMERA>`, v1's form), by frame, each with its camera.
fn boxes_2d(
    table: &Arc<Table>,
    check: &Check<'_>,
    projected: bool,
) -> Result<HashMap<i64, Vec<(i32, proto::Label)>>, V2Error> {
    let c = table.component;
    let object = if projected { LASER_OBJECT } else { CAMERA_OBJECT };
    let mut cols = vec![
        Col::key(SEGMENT),
        Col::key(TIMESTAMP),
        Col::key(CAMERA),
        Col::key(object),
        Col::data(c, "type"),
    ];
    cols.extend(BOX2.iter().map(|f| Col::data(c, f)));
    if !projected {
        cols.extend(["difficulty_level.detection", "difficulty_level.tracking"].map(|f| Col::optional(c, f)));
    }
    let rows = table.batches(&cols, 1024)?.collect(|rows, i| {
        let ts = check.timestamp(rows, i)?;
        let camera = rows.need(CAMERA, i, |v| v.i32())?;
        let object: String = rows.need(object, i, Value::str)?;
        let id = if projected {
            let name = CameraName::from_proto(camera)
                .ok_or_else(|| rows.error(i, format!("camera name {camera} is not a ring camera")))?;
            format!("{object}_{name}")
        } else {
            object
        };
        let mut v = [0.0f64; 4];
        for (slot, f) in v.iter_mut().zip(BOX2) {
            *slot = rows.need(&c.column(f), i, |v| v.f64())?;
        }
        let label = proto::Label {
            r#box: Some(proto::LabelBox {
                center_x: Some(v[0]),
                center_y: Some(v[1]),
                length: Some(v[2]),
                width: Some(v[3]),
                ..Default::default()
            }),
            r#type: Some(rows.need(&c.column("type"), i, |v| v.i32())?),
            id: Some(id),
            detection_difficulty_level: rows.with(&c.column("difficulty_level.detection"), i, |v| v.i32())?,
            tracking_difficulty_level: rows.with(&c.column("difficulty_level.tracking"), i, |v| v.i32())?,
            ..Default::default()
        };
        Ok((ts, (camera, label)))
    })?;
    let mut out: HashMap<i64, Vec<(i32, proto::Label)>> = HashMap::new();
    for (ts, label) in rows {
        out.entry(ts).or_default().push(label);
    }
    Ok(out)
}

/// A streamed per-frame component: decoded batch by batch, handed out by frame.
struct Streamed<R> {
    batches: Batches,
    /// The last file row of each frame.
    last_row: HashMap<i64, usize>,
    rows_read: usize,
    pending: HashMap<i64, Vec<R>>,
    decode: RowDecoder<R>,
    /// (timestamp, sensor name) of every row, to find duplicates.
    seen: BTreeSet<(i64, i64)>,
    sensor_key: &'static str,
}

fn stream<R>(
    table: Option<Arc<Table>>,
    check: &Check<'_>,
    sensor: &[&'static str; 1],
    data: Vec<Col>,
    decode: RowDecoder<R>,
) -> Result<Option<Streamed<R>>, V2Error> {
    table.map(|t| Streamed::open(t, check, sensor, data, decode)).transpose()
}

type RowDecoder<R> = fn(&Rows<'_>, usize) -> Result<R, V2Error>;

/// Rows per batch of a streamed component: about one frame's rows.
const STREAM_BATCH_ROWS: usize = 5;

impl<R> Streamed<R> {
    fn open(
        table: Arc<Table>,
        check: &Check<'_>,
        sensor: &[&'static str; 1],
        data: Vec<Col>,
        decode: RowDecoder<R>,
    ) -> Result<Self, V2Error> {
        let keys = [Col::key(SEGMENT), Col::key(TIMESTAMP)];
        let mut last_row = HashMap::new();
        let mut key_batches = table.batches(&keys, 4096)?;
        while let Some(rows) = key_batches.next_batch()? {
            for i in 0..rows.len() {
                let ts = check.timestamp(&rows, i)?;
                last_row.insert(ts, rows.file_row(i));
            }
        }
        let mut cols = vec![Col::key(TIMESTAMP), Col::key(sensor[0])];
        cols.extend(data);
        let batches = table.batches(&cols, STREAM_BATCH_ROWS)?;
        Ok(Streamed {
            batches,
            last_row,
            rows_read: 0,
            pending: HashMap::new(),
            decode,
            seen: BTreeSet::new(),
            sensor_key: sensor[0],
        })
    }

    /// Every row of frame `ts`, in file order.
    fn take(&mut self, ts: i64) -> Result<Vec<R>, V2Error> {
        if let Some(&last) = self.last_row.get(&ts) {
            while self.rows_read <= last {
                let Some(rows) = self.batches.next_batch()? else { break };
                for i in 0..rows.len() {
                    let row_ts: i64 = rows.need(TIMESTAMP, i, |v| v.int())?;
                    let sensor: i64 = rows.need(self.sensor_key, i, |v| v.int())?;
                    if !self.seen.insert((row_ts, sensor)) {
                        return Err(
                            rows.error(i, format!("a second row for sensor {sensor} at timestamp {row_ts}"))
                        );
                    }
                    let r = (self.decode)(&rows, i)?;
                    self.pending.entry(row_ts).or_default().push(r);
                }
                self.rows_read += rows.len();
            }
        }
        Ok(self.pending.remove(&ts).unwrap_or_default())
    }
}

fn image_cols() -> Vec<Col> {
    let c = Component::CameraImage;
    let mut cols = vec![Col::data(c, "image"), Col::optional(c, "pose.transform")];
    for f in [
        "velocity.linear_velocity.x",
        "velocity.linear_velocity.y",
        "velocity.linear_velocity.z",
        "velocity.angular_velocity.x",
        "velocity.angular_velocity.y",
        "velocity.angular_velocity.z",
        "pose_timestamp",
        "rolling_shutter_params.shutter",
        "rolling_shutter_params.camera_trigger_time",
        "rolling_shutter_params.camera_readout_done_time",
    ] {
        cols.push(Col::optional(c, f));
    }
    cols
}

fn camera_image(rows: &Rows<'_>, i: usize) -> Result<(i32, proto::CameraImage), V2Error> {
    let c = Component::CameraImage;
    let camera = rows.need(CAMERA, i, |v| v.i32())?;
    let f32_of = |f: &str| rows.with(&c.column(&format!("velocity.linear_velocity.{f}")), i, |v| v.f32());
    let f64_of = |f: &str| rows.with(&c.column(f), i, |v| v.f64());
    let velocity = proto::Velocity {
        v_x: f32_of("x")?,
        v_y: f32_of("y")?,
        v_z: f32_of("z")?,
        w_x: f64_of("velocity.angular_velocity.x")?,
        w_y: f64_of("velocity.angular_velocity.y")?,
        w_z: f64_of("velocity.angular_velocity.z")?,
    };
    let has_velocity = velocity != proto::Velocity::default();
    let image = proto::CameraImage {
        name: Some(camera),
        image: Some(rows.need(&c.column("image"), i, Value::bin)?),
        pose: transform(rows, &c.column("pose.transform"), i)?,
        velocity: has_velocity.then_some(velocity),
        pose_timestamp: f64_of("pose_timestamp")?,
        shutter: f64_of("rolling_shutter_params.shutter")?,
        camera_trigger_time: f64_of("rolling_shutter_params.camera_trigger_time")?,
        camera_readout_done_time: f64_of("rolling_shutter_params.camera_readout_done_time")?,
        camera_segmentation_label: None,
    };
    Ok((camera, image))
}

fn segmentation_cols() -> Vec<Col> {
    let c = Component::CameraSegmentation;
    vec![
        Col::data(c, "panoptic_label_divisor"),
        Col::data(c, "panoptic_label"),
        Col::optional(c, "sequence_id"),
    ]
}

fn segmentation_row(rows: &Rows<'_>, i: usize) -> Result<(i32, proto::CameraSegmentationLabel), V2Error> {
    let c = Component::CameraSegmentation;
    let camera = rows.need(CAMERA, i, |v| v.i32())?;
    let label = proto::CameraSegmentationLabel {
        panoptic_label_divisor: rows.with(&c.column("panoptic_label_divisor"), i, |v| v.i32())?,
        panoptic_label: rows.with(&c.column("panoptic_label"), i, Value::bin)?,
        sequence_id: rows.with(&c.column("sequence_id"), i, Value::str)?,
        ..Default::default()
    };
    Ok((camera, label))
}

fn two_returns_cols(c: Component) -> Vec<Col> {
    ["range_image_return1", "range_image_return2"]
        .iter()
        .flat_map(|r| [Col::optional(c, &format!("{r}.values")), Col::optional(c, &format!("{r}.shape"))])
        .collect()
}

fn pose_cols() -> Vec<Col> {
    let c = Component::LidarPose;
    vec![Col::data(c, "range_image_return1.values"), Col::data(c, "range_image_return1.shape")]
}

fn laser(rows: &Rows<'_>, i: usize) -> Result<LaserName, V2Error> {
    let raw = rows.need(LASER, i, |v| v.i32())?;
    LaserName::from_proto(raw).ok_or_else(|| rows.error(i, format!("laser name {raw} is not a Waymo LiDAR")))
}

/// The matrix of `<return>.values` and `<return>.shape`: `None` when both are null.
fn matrix(rows: &Rows<'_>, i: usize, ret: &str, channels: usize) -> Result<Option<Matrix<f32>>, V2Error> {
    let c = rows.table.component;
    let values = rows.with(&c.column(&format!("{ret}.values")), i, Value::f32s)?;
    let shape = rows.with(&c.column(&format!("{ret}.shape")), i, Value::ints)?;
    let (values, shape) = match (values, shape) {
        (None, None) => return Ok(None),
        (Some(v), Some(s)) => (v, s),
        _ => return Err(rows.error(i, format!("{ret}: values and shape must both be given"))),
    };
    let dims: Vec<usize> = shape.iter().map(|d| usize::try_from(*d).unwrap_or(usize::MAX)).collect();
    let expected = dims.iter().try_fold(1usize, |acc, d| acc.checked_mul(*d));
    if dims.len() != 3 || dims[2] != channels || expected != Some(values.len()) {
        return Err(rows.error(
            i,
            format!("{ret}: shape {shape:?} does not fit {} values of {channels} channels", values.len()),
        ));
    }
    Ok(Some(Matrix { dims, data: values }))
}

fn lidar_row(rows: &Rows<'_>, i: usize) -> Result<TwoReturns<f32>, V2Error> {
    let name = laser(rows, i)?;
    Ok((name, [matrix(rows, i, "range_image_return1", 4)?, matrix(rows, i, "range_image_return2", 4)?]))
}

fn pose_row(rows: &Rows<'_>, i: usize) -> Result<(LaserName, Matrix<f32>), V2Error> {
    let name = laser(rows, i)?;
    let m = matrix(rows, i, "range_image_return1", 6)?
        .ok_or_else(|| rows.error(i, "range_image_return1 is null"))?;
    Ok((name, m))
}

/// Camera projections, stored as floats in v2 though they are integers (camera name, x, y).
fn projection_row(rows: &Rows<'_>, i: usize) -> Result<TwoReturns<i32>, V2Error> {
    let name = laser(rows, i)?;
    let to_i32 = |ret: &str| -> Result<Option<Matrix<i32>>, V2Error> {
        let Some(m) = matrix(rows, i, ret, 6)? else { return Ok(None) };
        // Two branch-free passes (they vectorise): convert, then compare back.
        #[allow(clippy::cast_possible_truncation)]
        let data: Vec<i32> = m.data.iter().map(|v| *v as i32).collect();
        #[allow(clippy::cast_precision_loss)]
        let exact = m.data.iter().zip(&data).fold(true, |ok, (v, x)| ok & (*x as f32 == *v));
        if !exact {
            #[allow(clippy::cast_precision_loss)]
            let bad = m.data.iter().zip(&data).find(|(v, x)| **x as f32 != **v).map_or(f32::NAN, |(v, _)| *v);
            return Err(rows.error(i, format!("{ret}: camera projection value {bad} is not an integer")));
        }
        Ok(Some(Matrix { dims: m.dims, data }))
    };
    Ok((name, [to_i32("range_image_return1")?, to_i32("range_image_return2")?]))
}
