//! Writing v1 `Frame` messages as v2 components, following Waymo's compat mapping
//! (`v2/perception/compat_v1`): one row per (frame, camera), (frame, laser) or (frame, object),
//! range images decompressed, camera projections as floats, the per-segment calibrations once.
//! Files are written to temporary siblings and renamed into place by [`SegmentWriter::finish`],
//! so an interrupted write leaves no component file behind.

use crate::error::V2Error;
use crate::schema::{
    BOX2, BOX3, CAMERA, CAMERA_OBJECT, Component, INTRINSIC, LASER, LASER_OBJECT, SEGMENT, SYNCED_BOX3,
    TIMESTAMP,
};
use crate::value::{self, Value};
use arrow_array::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use ringaug_decode::lidar::{Matrix, decompress_matrix_float, decompress_matrix_i32};
use ringaug_decode::{AtomicFile, CameraName, proto};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// Rows per row group: about ten frames of the large components, so that a reader streams.
fn row_group_rows(c: Component) -> usize {
    match c {
        Component::CameraImage | Component::CameraSegmentation => 50,
        Component::Lidar | Component::LidarPose | Component::LidarCameraProjection => 50,
        _ => 8192,
    }
}

/// Writes the components of one segment under `<root>/<component>/<segment>.parquet`.
pub struct SegmentWriter {
    root: PathBuf,
    segment: String,
    tables: BTreeMap<Component, TableWriter>,
    calibrations_written: bool,
}

/// One component's file being written: rows buffered up to a row group, then handed to Parquet.
struct TableWriter {
    component: Component,
    path: PathBuf,
    columns: Vec<String>,
    index: HashMap<String, usize>,
    buffered: Vec<Vec<Value>>,
    writer: ArrowWriter<AtomicFile>,
}

impl TableWriter {
    fn create(root: &Path, segment: &str, component: Component) -> Result<Self, V2Error> {
        let dir = root.join(component.tag());
        std::fs::create_dir_all(&dir).map_err(|source| V2Error::Io { path: dir.clone(), source })?;
        let path = dir.join(format!("{segment}.parquet"));
        let file = AtomicFile::create(&path).map_err(|source| V2Error::Io { path: path.clone(), source })?;
        let schema = component.schema();
        let props = WriterProperties::builder()
            .set_compression(Compression::SNAPPY)
            .set_max_row_group_row_count(Some(row_group_rows(component)))
            .build();
        let writer = ArrowWriter::try_new(file, schema.clone(), Some(props)).map_err(|e| V2Error::Write {
            path: path.clone(),
            component,
            message: e.to_string(),
        })?;
        let columns: Vec<String> = schema.fields().iter().map(|f| f.name().clone()).collect();
        let index = columns.iter().enumerate().map(|(i, c)| (c.clone(), i)).collect();
        let buffered = vec![Vec::new(); columns.len()];
        Ok(TableWriter { component, path, columns, index, buffered, writer })
    }

    fn error(&self, message: impl Into<String>) -> V2Error {
        V2Error::Write { path: self.path.clone(), component: self.component, message: message.into() }
    }

    /// Append a row; columns not named are null. A name outside the schema is a bug.
    fn push(&mut self, row: Vec<(String, Value)>) -> Result<(), V2Error> {
        let mut cells: Vec<Value> = vec![Value::Null; self.columns.len()];
        for (name, v) in row {
            let i = *self
                .index
                .get(&name)
                .ok_or_else(|| self.error(format!("no column `{name}` in the schema")))?;
            cells[i] = v;
        }
        for (column, cell) in self.buffered.iter_mut().zip(cells) {
            column.push(cell);
        }
        if self.buffered[0].len() >= row_group_rows(self.component) {
            self.flush()?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), V2Error> {
        if self.buffered[0].is_empty() {
            return Ok(());
        }
        let schema = self.component.schema();
        let mut arrays = Vec::with_capacity(self.columns.len());
        let buffered = std::mem::replace(&mut self.buffered, vec![Vec::new(); self.columns.len()]);
        for (field, values) in schema.fields().iter().zip(buffered) {
            let array = value::build(field.data_type(), values);
            arrays.push(array.map_err(|m| self.error(format!("`{}`: {m}", field.name())))?);
        }
        let batch = RecordBatch::try_new(schema, arrays).map_err(|e| self.error(e.to_string()))?;
        self.writer.write(&batch).map_err(|e| self.error(e.to_string()))?;
        self.writer.flush().map_err(|e| self.error(e.to_string()))
    }

    fn finish(mut self) -> Result<PathBuf, V2Error> {
        self.flush()?;
        let path = self.path.clone();
        let file = self.writer.into_inner().map_err(|e| V2Error::Write {
            path: path.clone(),
            component: self.component,
            message: e.to_string(),
        })?;
        file.commit().map_err(|source| V2Error::Io { path: path.clone(), source })?;
        Ok(path)
    }
}

/// A row under construction.
struct Row {
    component: Component,
    cells: Vec<(String, Value)>,
}

impl Row {
    fn new(component: Component, segment: &str) -> Self {
        Row { component, cells: vec![(SEGMENT.to_owned(), Value::Str(segment.to_owned()))] }
    }
    fn key(mut self, name: &str, v: Value) -> Self {
        self.cells.push((name.to_owned(), v));
        self
    }
    fn set(&mut self, field: &str, v: Value) {
        self.cells.push((self.component.column(field), v));
    }
    fn opt_f64(&mut self, field: &str, v: Option<f64>) {
        self.set(field, v.map_or(Value::Null, Value::F64));
    }
    fn opt_int(&mut self, field: &str, v: Option<i32>) {
        self.set(field, v.map_or(Value::Null, |x| Value::Int(i64::from(x))));
    }
}

impl SegmentWriter {
    /// Start writing segment `segment` under `root`.
    pub fn create(root: &Path, segment: &str) -> Result<Self, V2Error> {
        std::fs::create_dir_all(root).map_err(|source| V2Error::Io { path: root.to_owned(), source })?;
        Ok(SegmentWriter {
            root: root.to_owned(),
            segment: segment.to_owned(),
            tables: BTreeMap::new(),
            calibrations_written: false,
        })
    }

    fn emit(&mut self, row: Row) -> Result<(), V2Error> {
        let c = row.component;
        if !self.tables.contains_key(&c) {
            let t = TableWriter::create(&self.root, &self.segment, c)?;
            self.tables.insert(c, t);
        }
        match self.tables.get_mut(&c) {
            Some(t) => t.push(row.cells),
            None => Ok(()),
        }
    }

    /// Add one v1 frame of this segment.
    pub fn push(&mut self, frame: &proto::Frame) -> Result<(), V2Error> {
        let ts = frame.timestamp_micros.unwrap_or(0);
        let context = frame.context.clone().unwrap_or_default();
        if !self.calibrations_written {
            self.calibrations(&context)?;
            self.calibrations_written = true;
        }
        let frame_row = |c: Component, seg: &str| Row::new(c, seg).key(TIMESTAMP, Value::Int(ts));
        let mut pose = frame_row(Component::VehiclePose, &self.segment);
        pose.set("world_from_vehicle.transform", transform(frame.pose.as_ref()));
        self.emit(pose)?;
        if let Some(stats) = &context.stats {
            let mut row = frame_row(Component::Stats, &self.segment);
            stats_row(&mut row, stats);
            self.emit(row)?;
        }
        for image in &frame.images {
            self.image(frame_row(Component::CameraImage, &self.segment), image)?;
            if let Some(seg) = &image.camera_segmentation_label {
                let mut row = frame_row(Component::CameraSegmentation, &self.segment)
                    .key(CAMERA, Value::Int(i64::from(image.name.unwrap_or(0))));
                segmentation_row(&mut row, seg);
                self.emit(row)?;
            }
        }
        for laser in &frame.lasers {
            self.laser(ts, laser)?;
        }
        for label in &frame.laser_labels {
            self.laser_label(ts, label)?;
        }
        for group in &frame.camera_labels {
            for label in &group.labels {
                self.camera_label(ts, group.name.unwrap_or(0), label, false)?;
            }
        }
        for group in &frame.projected_lidar_labels {
            for label in &group.labels {
                self.camera_label(ts, group.name.unwrap_or(0), label, true)?;
            }
        }
        Ok(())
    }

    fn calibrations(&mut self, context: &proto::Context) -> Result<(), V2Error> {
        for cal in &context.camera_calibrations {
            let mut row = Row::new(Component::CameraCalibration, &self.segment)
                .key(CAMERA, Value::Int(i64::from(cal.name.unwrap_or(0))));
            for (i, f) in INTRINSIC.iter().enumerate() {
                row.opt_f64(f, cal.intrinsic.get(i).copied());
            }
            row.set("extrinsic.transform", transform(cal.extrinsic.as_ref()));
            row.opt_int("width", cal.width);
            row.opt_int("height", cal.height);
            row.opt_int("rolling_shutter_direction", cal.rolling_shutter_direction);
            self.emit(row)?;
        }
        for cal in &context.laser_calibrations {
            let mut row = Row::new(Component::LidarCalibration, &self.segment)
                .key(LASER, Value::Int(i64::from(cal.name.unwrap_or(0))));
            row.set("extrinsic.transform", transform(cal.extrinsic.as_ref()));
            row.opt_f64("beam_inclination.min", cal.beam_inclination_min);
            row.opt_f64("beam_inclination.max", cal.beam_inclination_max);
            // Waymo leaves the values null when the beams are uniform (no list in v1).
            let values = if cal.beam_inclinations.is_empty() {
                Value::Null
            } else {
                Value::F64s(cal.beam_inclinations.clone())
            };
            row.set("beam_inclination.values", values);
            self.emit(row)?;
        }
        Ok(())
    }

    fn image(&mut self, mut row: Row, image: &proto::CameraImage) -> Result<(), V2Error> {
        row = row.key(CAMERA, Value::Int(i64::from(image.name.unwrap_or(0))));
        row.set("image", image.image.clone().map_or(Value::Null, Value::Bin));
        row.set("pose.transform", transform(image.pose.as_ref()));
        let v = image.velocity.clone().unwrap_or_default();
        for (f, x) in [("x", v.v_x), ("y", v.v_y), ("z", v.v_z)] {
            row.set(&format!("velocity.linear_velocity.{f}"), x.map_or(Value::Null, Value::F32));
        }
        for (f, x) in [("x", v.w_x), ("y", v.w_y), ("z", v.w_z)] {
            row.opt_f64(&format!("velocity.angular_velocity.{f}"), x);
        }
        row.opt_f64("pose_timestamp", image.pose_timestamp);
        row.opt_f64("rolling_shutter_params.shutter", image.shutter);
        row.opt_f64("rolling_shutter_params.camera_trigger_time", image.camera_trigger_time);
        row.opt_f64("rolling_shutter_params.camera_readout_done_time", image.camera_readout_done_time);
        self.emit(row)
    }

    fn laser(&mut self, ts: i64, laser: &proto::Laser) -> Result<(), V2Error> {
        let name = laser.name.unwrap_or(0);
        let returns = [laser.ri_return1.as_ref(), laser.ri_return2.as_ref()];
        let (root, segment) = (self.root.clone(), self.segment.clone());
        let err = |what: &str, m: String| V2Error::Write {
            path: root.clone(),
            component: Component::Lidar,
            message: format!("frame {ts}, laser {name}: {what}: {m}"),
        };
        let row = |c: Component| {
            Row::new(c, &segment).key(TIMESTAMP, Value::Int(ts)).key(LASER, Value::Int(i64::from(name)))
        };
        // The pose image lives on the first return.
        if let Some(bytes) = returns[0].and_then(|ri| ri.range_image_pose_compressed.as_ref()) {
            let m = decompress_matrix_float(bytes, 6).map_err(|m| err("pose image", m))?;
            let mut pose = row(Component::LidarPose);
            set_matrix_f32(&mut pose, "range_image_return1", m);
            self.emit(pose)?;
        }
        let (mut lidar, mut projection) = (row(Component::Lidar), row(Component::LidarCameraProjection));
        let (mut any_range, mut any_projection) = (false, false);
        for (k, ri) in returns.iter().enumerate() {
            let prefix = format!("range_image_return{}", k + 1);
            let Some(ri) = ri else { continue };
            if let Some(bytes) = &ri.range_image_compressed {
                let m = decompress_matrix_float(bytes, 4).map_err(|m| err("range image", m))?;
                set_matrix_f32(&mut lidar, &prefix, m);
                any_range = true;
            }
            if let Some(bytes) = &ri.camera_projection_compressed {
                let m = decompress_matrix_i32(bytes, 6).map_err(|m| err("camera projection", m))?;
                #[allow(clippy::cast_precision_loss)]
                let as_f32 = Matrix { dims: m.dims, data: m.data.iter().map(|v| *v as f32).collect() };
                set_matrix_f32(&mut projection, &prefix, as_f32);
                any_projection = true;
            }
        }
        // Waymo skips a laser whose returns are both absent.
        if any_range {
            self.emit(lidar)?;
        }
        if any_projection {
            self.emit(projection)?;
        }
        Ok(())
    }

    fn laser_label(&mut self, ts: i64, label: &proto::Label) -> Result<(), V2Error> {
        let Some(b) = &label.r#box else { return Ok(()) };
        let id = label.id.clone().unwrap_or_default();
        let mut row = Row::new(Component::LidarBox, &self.segment)
            .key(TIMESTAMP, Value::Int(ts))
            .key(LASER_OBJECT, Value::Str(id.clone()));
        set_box3(&mut row, &BOX3, b);
        row.opt_int("type", label.r#type);
        row.opt_int("num_lidar_points_in_box", label.num_lidar_points_in_box);
        row.opt_int("num_top_lidar_points_in_box", label.num_top_lidar_points_in_box);
        if let Some(m) = &label.metadata {
            // Waymo's mapping: a missing z is 0 ("the average value of speed_z is ~0").
            for (name, v) in [
                ("speed", [m.speed_x, m.speed_y, m.speed_z]),
                ("acceleration", [m.accel_x, m.accel_y, m.accel_z]),
            ] {
                row.opt_f64(&format!("{name}.x"), v[0]);
                row.opt_f64(&format!("{name}.y"), v[1]);
                row.opt_f64(&format!("{name}.z"), Some(v[2].unwrap_or(0.0)));
            }
        }
        set_difficulty(&mut row, label);
        self.emit(row)?;
        if let (Some(camera), Some(synced)) =
            (label.most_visible_camera_name.as_deref(), &label.camera_synced_box)
            && !camera.is_empty()
        {
            let camera = CameraName::parse(camera).map_or(0, CameraName::to_proto);
            let mut row = Row::new(Component::LidarCameraSyncedBox, &self.segment)
                .key(TIMESTAMP, Value::Int(ts))
                .key(LASER_OBJECT, Value::Str(id));
            row.set("most_visible_camera_name", Value::Int(i64::from(camera)));
            set_box3(&mut row, &SYNCED_BOX3, synced);
            self.emit(row)?;
        }
        Ok(())
    }

    fn camera_label(
        &mut self,
        ts: i64,
        camera: i32,
        label: &proto::Label,
        projected: bool,
    ) -> Result<(), V2Error> {
        let Some(b) = &label.r#box else { return Ok(()) };
        let id = label.id.clone().unwrap_or_default();
        let (component, object_key, object) = if projected {
            // v1's id is `<laser object id>_<CAMERA>`; v2 splits the camera into its key.
            let camera_name = CameraName::from_proto(camera).map(CameraName::as_str).unwrap_or_default();
            let object =
                id.strip_suffix(camera_name).and_then(|s| s.strip_suffix('_')).unwrap_or(&id).to_owned();
            (Component::ProjectedLidarBox, LASER_OBJECT, object)
        } else {
            (Component::CameraBox, CAMERA_OBJECT, id)
        };
        let mut row = Row::new(component, &self.segment)
            .key(TIMESTAMP, Value::Int(ts))
            .key(CAMERA, Value::Int(i64::from(camera)))
            .key(object_key, Value::Str(object));
        for (f, v) in BOX2.iter().zip([b.center_x, b.center_y, b.length, b.width]) {
            row.opt_f64(f, v);
        }
        row.opt_int("type", label.r#type);
        if !projected {
            set_difficulty(&mut row, label);
        }
        self.emit(row)
    }

    /// Write every component file (those that got rows) into place; returns their paths.
    pub fn finish(self) -> Result<Vec<PathBuf>, V2Error> {
        let mut out = Vec::new();
        for (_, t) in self.tables {
            out.push(t.finish()?);
        }
        Ok(out)
    }
}

fn transform(t: Option<&proto::Transform>) -> Value {
    match t {
        Some(t) if t.transform.len() == 16 => Value::F64s(t.transform.clone()),
        _ => Value::Null,
    }
}

fn set_matrix_f32(row: &mut Row, prefix: &str, m: Matrix<f32>) {
    row.set(
        &format!("{prefix}.shape"),
        Value::Ints(m.dims.iter().map(|d| i64::try_from(*d).unwrap_or(i64::MAX)).collect()),
    );
    row.set(&format!("{prefix}.values"), Value::F32s(m.data));
}

fn set_box3(row: &mut Row, fields: &[&str; 7], b: &proto::LabelBox) {
    let v = [b.center_x, b.center_y, b.center_z, b.length, b.width, b.height, b.heading];
    for (f, x) in fields.iter().zip(v) {
        row.opt_f64(f, x);
    }
}

fn set_difficulty(row: &mut Row, label: &proto::Label) {
    if label.detection_difficulty_level.is_some() || label.tracking_difficulty_level.is_some() {
        row.opt_int("difficulty_level.detection", Some(label.detection_difficulty_level.unwrap_or(0)));
        row.opt_int("difficulty_level.tracking", Some(label.tracking_difficulty_level.unwrap_or(0)));
    }
}

fn stats_row(row: &mut Row, s: &proto::Stats) {
    for (f, v) in [("time_of_day", &s.time_of_day), ("location", &s.location), ("weather", &s.weather)] {
        row.set(f, v.clone().map_or(Value::Null, Value::Str));
    }
    for (group, counts) in
        [("lidar_object_counts", &s.laser_object_counts), ("camera_object_counts", &s.camera_object_counts)]
    {
        if counts.is_empty() {
            continue;
        }
        row.set(
            &format!("{group}.types"),
            Value::Ints(counts.iter().map(|c| i64::from(c.r#type.unwrap_or(0))).collect()),
        );
        row.set(
            &format!("{group}.counts"),
            Value::Ints(counts.iter().map(|c| i64::from(c.count.unwrap_or(0))).collect()),
        );
    }
}

fn segmentation_row(row: &mut Row, s: &proto::CameraSegmentationLabel) {
    row.opt_int("panoptic_label_divisor", s.panoptic_label_divisor);
    row.set("panoptic_label", s.panoptic_label.clone().map_or(Value::Null, Value::Bin));
    let m = &s.instance_id_to_global_id_mapping;
    row.set(
        "instance_id_to_global_id_mapping.local_instance_ids",
        Value::Ints(m.iter().map(|x| i64::from(x.local_instance_id.unwrap_or(0))).collect()),
    );
    row.set(
        "instance_id_to_global_id_mapping.global_instance_ids",
        Value::Ints(m.iter().map(|x| i64::from(x.global_instance_id.unwrap_or(0))).collect()),
    );
    row.set(
        "instance_id_to_global_id_mapping.is_tracked",
        Value::Bools(m.iter().map(|x| x.is_tracked.unwrap_or(false)).collect()),
    );
    row.set("sequence_id", s.sequence_id.clone().map_or(Value::Null, Value::Str));
    row.set("num_cameras_covered", s.num_cameras_covered.clone().map_or(Value::Null, Value::Bin));
}

/// What [`convert_tfrecord`] wrote.
#[derive(Clone, Debug)]
pub struct Converted {
    /// The segment (`Context.name` of its frames).
    pub segment: String,
    /// Frames converted.
    pub frames: usize,
    /// The component files written.
    pub files: Vec<PathBuf>,
}

/// Convert a v1 segment (one TFRecord of `Frame`s, all of one segment) into v2 components under
/// `root`, as Waymo's compat mapping does.
pub fn convert_tfrecord(tfrecord: &Path, root: &Path) -> Result<Converted, V2Error> {
    use prost::Message as _;
    let v1 = |message: String| V2Error::V1 { path: tfrecord.to_owned(), message };
    let records = ringaug_decode::tfrecord::open(tfrecord, ringaug_decode::ReaderOptions::default())
        .map_err(|e| v1(e.to_string()))?;
    let mut writer: Option<SegmentWriter> = None;
    let mut frames = 0usize;
    let mut segment = String::new();
    for (index, record) in records.enumerate() {
        let record = record.map_err(|e| v1(e.to_string()))?;
        let frame =
            proto::Frame::decode(record.data.as_slice()).map_err(|e| v1(format!("record {index}: {e}")))?;
        let name = frame
            .context
            .as_ref()
            .and_then(|c| c.name.clone())
            .ok_or_else(|| v1(format!("record {index}: no Context.name")))?;
        let w = match &mut writer {
            Some(w) => {
                if name != segment {
                    return Err(v1(format!("record {index} is of segment {name}, not {segment}")));
                }
                w
            }
            None => {
                segment = name.clone();
                writer.insert(SegmentWriter::create(root, &name)?)
            }
        };
        w.push(&frame)?;
        frames += 1;
    }
    let writer = writer.ok_or_else(|| v1("holds no records: nothing to convert".into()))?;
    Ok(Converted { segment, frames, files: writer.finish()? })
}
