//! LiDAR: calibrations, range images, and their conversion to vehicle-frame points.
//!
//! A range image is a zlib-compressed `MatrixFloat` [H, W, 4] (range, intensity, elongation,
//! is-in-no-label-zone). Row 0 is the highest beam: TOP uses its `beam_inclinations` (stored
//! ascending) reversed; the short-range LiDARs use H uniform inclinations between min and max,
//! reversed. Column c looks at sensor azimuth `(2(W − c − 0.5)/W − 1)π − yaw(extrinsic)`, so the
//! centre column points along vehicle +x. A pixel becomes `r·(cos i cos a, cos i sin a, sin i)` in
//! the sensor frame, then the extrinsic takes it to the vehicle frame. TOP also carries a
//! per-pixel pose image [H, W, 6] (roll, pitch, yaw, x, y, z = the vehicle pose when that pixel
//! fired); its points go to the global frame with that pose and back with `Frame.pose⁻¹`, which
//! removes the rolling motion of the sweep. Pixels with range ≤ 0 are no return.

use crate::frame_error::FrameError;
use crate::names::{CameraName, LaserName};
use crate::proto;
use flate2::Compression;
use flate2::read::ZlibDecoder;
use flate2::write::ZlibEncoder;
use prost::Message;
pub use ringaug_core::points::{CameraProjection, LidarPoint, PointColumns};
use ringaug_geometry::{DMat3, DVec3, Global, LidarSensor, Point3, Rigid3, Vehicle};
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::io::{Read, Write};

/// Calibration of one LiDAR.
#[derive(Clone, Debug, PartialEq)]
pub struct LidarCalibration {
    /// Which LiDAR.
    pub name: LaserName,
    /// Sensor pose in the vehicle frame.
    pub vehicle_from_sensor: Rigid3<Vehicle, LidarSensor>,
    /// Per-beam inclinations (rad), ascending (lowest beam first); empty when uniform.
    pub beam_inclinations: Vec<f64>,
    /// Lowest inclination (rad).
    pub beam_inclination_min: f64,
    /// Highest inclination (rad).
    pub beam_inclination_max: f64,
}

impl LidarCalibration {
    /// Inclination of each range-image row (row 0 = highest beam).
    pub fn row_inclinations(&self, height: usize) -> Result<Vec<f64>, String> {
        let mut incl: Vec<f64> = if self.beam_inclinations.is_empty() {
            let (lo, hi) = (self.beam_inclination_min, self.beam_inclination_max);
            (0..height).map(|i| lo + (i as f64 + 0.5) / height as f64 * (hi - lo)).collect()
        } else if self.beam_inclinations.len() == height {
            self.beam_inclinations.clone()
        } else {
            return Err(format!(
                "{} beam inclinations for a range image of {height} rows",
                self.beam_inclinations.len()
            ));
        };
        incl.reverse();
        Ok(incl)
    }

    /// Sensor-frame azimuth of each range-image column.
    pub fn column_azimuths(&self, width: usize) -> Vec<f64> {
        let yaw = self.vehicle_from_sensor.yaw();
        (0..width).map(|c| (2.0 * (width as f64 - c as f64 - 0.5) / width as f64 - 1.0) * PI - yaw).collect()
    }
}

/// The raw returns of one LiDAR, decoded to points only when asked for.
#[derive(Clone, Debug, PartialEq)]
pub struct LidarScan {
    /// Which LiDAR.
    pub name: LaserName,
    /// First and second return; `None` where absent.
    pub returns: [Option<ReturnImages>; 2],
}

/// The images of one return: as v1 stores them (zlib-compressed matrices, kept compressed until
/// asked for) or as v2 does (plain matrices).
#[derive(Clone, Debug, PartialEq)]
pub struct ReturnImages {
    /// [H, W, 4]: range (m), intensity, elongation, is-in-no-label-zone.
    pub range_image: Packed<f32>,
    /// [H, W, 6]: two (camera name, x, y) triples; absent where not given.
    pub camera_projection: Option<Packed<i32>>,
    /// [H, W, 6]: roll, pitch, yaw, x, y, z of the vehicle pose when each pixel fired (TOP, on
    /// the first return only).
    pub pose: Option<Packed<f32>>,
}

/// A matrix as stored: zlib of a serialized `Matrix*` message (v1), or already decoded (v2, and
/// v1's deprecated uncompressed field).
#[derive(Clone, Debug, PartialEq)]
pub enum Packed<T> {
    /// zlib-compressed serialized `MatrixFloat` / `MatrixInt32`.
    Zlib(Vec<u8>),
    /// Decoded values with their shape.
    Plain(Matrix<T>),
}

impl Packed<f32> {
    /// The matrix, checked to be [H, W, `channels`].
    pub fn unpack(&self, channels: usize) -> Result<std::borrow::Cow<'_, Matrix<f32>>, String> {
        match self {
            Packed::Zlib(bytes) => decompress_matrix_float(bytes, channels).map(std::borrow::Cow::Owned),
            Packed::Plain(m) => check_plain(m, channels).map(|()| std::borrow::Cow::Borrowed(m)),
        }
    }
}

impl Packed<i32> {
    /// The matrix, checked to be [H, W, `channels`].
    pub fn unpack(&self, channels: usize) -> Result<std::borrow::Cow<'_, Matrix<i32>>, String> {
        match self {
            Packed::Zlib(bytes) => decompress_matrix_i32(bytes, channels).map(std::borrow::Cow::Owned),
            Packed::Plain(m) => check_plain(m, channels).map(|()| std::borrow::Cow::Borrowed(m)),
        }
    }
}

fn check_plain<T>(m: &Matrix<T>, channels: usize) -> Result<(), String> {
    let dims = &m.dims;
    if dims.len() != 3 || dims[2] != channels {
        return Err(format!("expected shape [H, W, {channels}], got {dims:?}"));
    }
    if dims.iter().try_fold(1usize, |acc, d| acc.checked_mul(*d)) != Some(m.data.len()) {
        return Err(format!("shape {dims:?} does not match {} values", m.data.len()));
    }
    Ok(())
}

impl ReturnImages {
    /// The images of a v1 `RangeImage` message (moved, not copied); `None` when it holds no
    /// range image. The shape of the deprecated uncompressed form is checked when unpacked.
    pub fn from_proto(ri: proto::RangeImage) -> Option<Self> {
        let range_image = match (ri.range_image_compressed, ri.range_image) {
            (Some(bytes), _) => Packed::Zlib(bytes),
            (None, Some(m)) => {
                let dims = m.shape.map(|s| s.dims).unwrap_or_default();
                let dims = dims.iter().map(|d| usize::try_from(*d).unwrap_or(usize::MAX)).collect();
                Packed::Plain(Matrix { dims, data: m.data })
            }
            (None, None) => return None,
        };
        Some(Self {
            range_image,
            camera_projection: ri.camera_projection_compressed.map(Packed::Zlib),
            pose: ri.range_image_pose_compressed.map(Packed::Zlib),
        })
    }
}

/// A decoded row-major matrix with its shape.
#[derive(Clone, Debug, PartialEq)]
pub struct Matrix<T> {
    /// Dimensions, outermost first, e.g. [H, W, C].
    pub dims: Vec<usize>,
    /// Values, row-major.
    pub data: Vec<T>,
}

impl<T: Copy> Matrix<T> {
    /// Value at (row, col, channel) of an [H, W, C] matrix.
    pub fn at(&self, row: usize, col: usize, channel: usize) -> T {
        let (w, c) = (self.dims[1], self.dims[2]);
        self.data[(row * w + col) * c + channel]
    }
}

fn shape_dims(shape: Option<&proto::MatrixShape>, len: usize, channels: usize) -> Result<Vec<usize>, String> {
    let dims: Vec<usize> = shape
        .map(|s| s.dims.iter().map(|d| usize::try_from(*d).unwrap_or(usize::MAX)).collect())
        .unwrap_or_default();
    if dims.len() != 3 || dims[2] != channels {
        return Err(format!("expected shape [H, W, {channels}], got {dims:?}"));
    }
    let expected = dims.iter().try_fold(1usize, |acc, d| acc.checked_mul(*d));
    if expected != Some(len) {
        return Err(format!("shape {dims:?} does not match {len} values"));
    }
    Ok(dims)
}

/// Upper bound on an inflated matrix: 64 MiB, far above a TOP range image (2.7 MB).
const MAX_INFLATED_BYTES: u64 = 64 << 20;

fn inflate(bytes: &[u8]) -> Result<Vec<u8>, String> {
    let mut out = Vec::with_capacity(bytes.len() * 3);
    ZlibDecoder::new(bytes)
        .take(MAX_INFLATED_BYTES + 1)
        .read_to_end(&mut out)
        .map_err(|e| format!("zlib: {e}"))?;
    if out.len() as u64 > MAX_INFLATED_BYTES {
        return Err(format!("inflates to more than {MAX_INFLATED_BYTES} bytes"));
    }
    Ok(out)
}

fn deflate(bytes: &[u8]) -> Vec<u8> {
    let mut enc = ZlibEncoder::new(Vec::with_capacity(bytes.len() / 2), Compression::default());
    // Writing into a Vec cannot fail.
    let _ = enc.write_all(bytes);
    enc.finish().unwrap_or_default()
}

/// Inflate and parse a zlib-compressed `MatrixFloat` with `channels` channels.
pub fn decompress_matrix_float(bytes: &[u8], channels: usize) -> Result<Matrix<f32>, String> {
    let m = parse_matrix_float(inflate(bytes)?.as_slice()).map_err(|e| format!("MatrixFloat: {e}"))?;
    let dims = shape_dims(m.shape.as_ref(), m.data.len(), channels)?;
    Ok(Matrix { dims, data: m.data })
}

/// A serialized `MatrixFloat`, parsed as `prost` parses it, with the packed values read in bulk
/// (`prost` reads them one at a time, about 65 instructions a value: 2% of a build). Fields it
/// does not expect (another wire type for `data` or `shape`, groups) and malformed input go
/// to `prost`, so the result and the errors are `prost`'s.
fn parse_matrix_float(bytes: &[u8]) -> Result<proto::MatrixFloat, prost::DecodeError> {
    parse_matrix_float_fast(bytes).map_or_else(|| proto::MatrixFloat::decode(bytes), Ok)
}

/// [`parse_matrix_float`] where the message holds only packed `data` (field 1), `shape`
/// (field 2, itself without groups) and unknown fields of the four plain wire types; `None`
/// otherwise.
fn parse_matrix_float_fast(mut buf: &[u8]) -> Option<proto::MatrixFloat> {
    let mut m = proto::MatrixFloat::default();
    while !buf.is_empty() {
        let (tag, wire, field, rest) = next_plain_field(buf)?;
        buf = rest;
        match (tag, wire) {
            (1, 2) if field.len() % 4 == 0 => {
                m.data.extend(field.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])))
            }
            // A shape with a group: prost's recursion limit counts the nesting from the
            // matrix, not from the shape, so it is prost's to decode.
            (2, 2) if plain_fields(field) => {
                m.shape.get_or_insert_with(Default::default).merge(field).ok()?
            }
            // The fields' other wire types (and a packed length that is no whole number of
            // floats, and a shape with a group) are prost's to accept or refuse.
            (1 | 2, _) => return None,
            _ => {}
        }
    }
    Some(m)
}

/// The field at the front of a message, when it is of a plain wire type (varint, 64-bit,
/// length-delimited, 32-bit): its tag, its wire type, its payload for a length-delimited field
/// (empty otherwise), and the bytes after it. `None` when it is cut short or malformed, has tag 0
/// or a key beyond 32 bits (prost's keys), or is a group.
fn next_plain_field(mut buf: &[u8]) -> Option<(u64, u64, &[u8], &[u8])> {
    let key = read_varint(&mut buf).filter(|k| *k <= u64::from(u32::MAX))?;
    let (tag, wire) = (key >> 3, key & 7);
    if tag == 0 {
        return None;
    }
    let (field, rest): (&[u8], &[u8]) = match wire {
        0 => {
            read_varint(&mut buf)?;
            (&[], buf)
        }
        1 => (&[], buf.get(8..)?),
        5 => (&[], buf.get(4..)?),
        2 => {
            let len = usize::try_from(read_varint(&mut buf)?).ok()?;
            (buf.get(..len)?, &buf[len..])
        }
        _ => return None,
    };
    Some((tag, wire, field, rest))
}

/// Whether a message is a sequence of well-formed fields of the plain wire types (no group).
fn plain_fields(mut buf: &[u8]) -> bool {
    while !buf.is_empty() {
        match next_plain_field(buf) {
            Some((_, _, _, rest)) => buf = rest,
            None => return false,
        }
    }
    true
}

/// A protobuf varint from the front of `buf` (at most 10 bytes); `None` when cut short or too
/// long.
fn read_varint(buf: &mut &[u8]) -> Option<u64> {
    let mut value = 0u64;
    for (k, &b) in buf.iter().enumerate().take(10) {
        value |= u64::from(b & 0x7f) << (7 * k);
        if b & 0x80 == 0 {
            if k == 9 && b > 1 {
                return None;
            }
            *buf = &buf[k + 1..];
            return Some(value);
        }
    }
    None
}

/// Inflate and parse a zlib-compressed `MatrixInt32` with `channels` channels.
pub fn decompress_matrix_i32(bytes: &[u8], channels: usize) -> Result<Matrix<i32>, String> {
    let m =
        proto::MatrixInt32::decode(inflate(bytes)?.as_slice()).map_err(|e| format!("MatrixInt32: {e}"))?;
    let dims = shape_dims(m.shape.as_ref(), m.data.len(), channels)?;
    Ok(Matrix { dims, data: m.data })
}

fn proto_shape(dims: &[usize]) -> Option<proto::MatrixShape> {
    Some(proto::MatrixShape { dims: dims.iter().map(|d| i32::try_from(*d).unwrap_or(i32::MAX)).collect() })
}

/// Serialize and zlib-compress a `MatrixFloat`, as Waymo stores range and pose images.
pub fn compress_matrix_float(m: &Matrix<f32>) -> Vec<u8> {
    let msg = proto::MatrixFloat { data: m.data.clone(), shape: proto_shape(&m.dims) };
    deflate(&msg.encode_to_vec())
}

/// Serialize and zlib-compress a `MatrixInt32`, as Waymo stores camera projections.
pub fn compress_matrix_i32(m: &Matrix<i32>) -> Vec<u8> {
    let msg = proto::MatrixInt32 { data: m.data.clone(), shape: proto_shape(&m.dims) };
    deflate(&msg.encode_to_vec())
}

/// Why a LiDAR could not be decoded.
#[derive(Debug, thiserror::Error)]
#[error("LiDAR {laser} return {return_number}: {message}")]
pub struct LidarError {
    /// Which LiDAR.
    pub laser: LaserName,
    /// 1 or 2.
    pub return_number: u8,
    /// What is wrong.
    pub message: String,
}

pub(crate) fn calibrations(
    cals: &[proto::LaserCalibration],
) -> Result<BTreeMap<LaserName, LidarCalibration>, FrameError> {
    let mut out = BTreeMap::new();
    for cal in cals {
        let raw = cal.name.unwrap_or(0);
        let name = LaserName::from_proto(raw)
            .ok_or_else(|| FrameError::Invalid(format!("laser calibration with unknown name {raw}")))?;
        let t = cal
            .extrinsic
            .as_ref()
            .ok_or_else(|| FrameError::Invalid(format!("laser {name}: no extrinsic")))?;
        let vehicle_from_sensor = Rigid3::try_from_row_major(&t.transform)
            .map_err(|source| FrameError::Transform { what: format!("extrinsic of laser {name}"), source })?;
        let c = LidarCalibration {
            name,
            vehicle_from_sensor,
            beam_inclinations: cal.beam_inclinations.clone(),
            beam_inclination_min: cal.beam_inclination_min.unwrap_or(0.0),
            beam_inclination_max: cal.beam_inclination_max.unwrap_or(0.0),
        };
        if out.insert(name, c).is_some() {
            return Err(FrameError::Duplicate(format!("calibration of laser {name}")));
        }
    }
    Ok(out)
}

pub(crate) fn scans(lasers: Vec<proto::Laser>) -> Result<BTreeMap<LaserName, LidarScan>, FrameError> {
    let mut out = BTreeMap::new();
    for laser in lasers {
        // Camera-only releases keep empty Laser entries (no name, no returns): skip them.
        if laser.name.is_none() && laser.ri_return1.is_none() && laser.ri_return2.is_none() {
            continue;
        }
        let raw = laser.name.unwrap_or(0);
        let name = LaserName::from_proto(raw)
            .ok_or_else(|| FrameError::Invalid(format!("laser entry with unknown name {raw}")))?;
        let returns = [
            laser.ri_return1.and_then(ReturnImages::from_proto),
            laser.ri_return2.and_then(ReturnImages::from_proto),
        ];
        let scan = LidarScan { name, returns };
        if out.insert(name, scan).is_some() {
            return Err(FrameError::Duplicate(format!("laser {name}")));
        }
    }
    Ok(out)
}

/// Vehicle pose of a TOP pixel from its pose-image values (roll, pitch, yaw, x, y, z):
/// R = Rz(yaw)·Ry(pitch)·Rx(roll).
fn pixel_pose(values: &[f32; 6]) -> Rigid3<Global, Vehicle> {
    let v = |c: usize| f64::from(values[c]);
    let rotation = DMat3::from_rotation_z(v(2)) * DMat3::from_rotation_y(v(1)) * DMat3::from_rotation_x(v(0));
    Rigid3::from_parts(rotation, DVec3::new(v(3), v(4), v(5)))
}

fn projection(cp: Option<&Matrix<i32>>, row: usize, col: usize, slot: usize) -> Option<CameraProjection> {
    let cp = cp?;
    let camera = CameraName::from_proto(cp.at(row, col, 3 * slot))?;
    Some(CameraProjection { camera, x: cp.at(row, col, 3 * slot + 1), y: cp.at(row, col, 3 * slot + 2) })
}

/// Decode one return of one LiDAR into vehicle-frame points, appending to `out`.
pub fn decode_return(
    calibration: &LidarCalibration,
    range_image: &ReturnImages,
    pose_image: Option<&Matrix<f32>>,
    frame_vehicle_from_global: &Rigid3<Vehicle, Global>,
    return_index: u8,
    out: &mut Vec<LidarPoint>,
) -> Result<(), LidarError> {
    let src = ReturnSource { calibration, range_image, pose_image, frame_vehicle_from_global, return_index };
    decode_return_with(&src, true, out, lidar_point)
}

/// What one return is decoded from.
struct ReturnSource<'a> {
    calibration: &'a LidarCalibration,
    range_image: &'a ReturnImages,
    pose_image: Option<&'a Matrix<f32>>,
    frame_vehicle_from_global: &'a Rigid3<Vehicle, Global>,
    return_index: u8,
}

/// One decoded range-image pixel, handed to the function that makes the output item.
struct Decoded<'a> {
    row: usize,
    col: usize,
    position: Point3<Vehicle>,
    range_image: &'a Matrix<f32>,
    projections: Option<&'a Matrix<i32>>,
    laser: LaserName,
    return_index: u8,
}

fn lidar_point(d: &Decoded<'_>) -> LidarPoint {
    let (ri, row, col) = (d.range_image, d.row, d.col);
    LidarPoint {
        position: d.position,
        range: ri.at(row, col, 0),
        intensity: ri.at(row, col, 1),
        elongation: ri.at(row, col, 2),
        in_no_label_zone: ri.at(row, col, 3) == 1.0,
        laser: d.laser,
        return_index: d.return_index,
        row: row as u16,
        col: col as u16,
        camera_projections: [projection(d.projections, row, col, 0), projection(d.projections, row, col, 1)],
    }
}

/// Vehicle-frame positions of the pose image's pixels, cached per column: Waymo's TOP pose image
/// holds one pose per firing, so the rows of a column almost always share it (each pixel is
/// still checked against the cached values).
struct PoseCache<'a> {
    pose: &'a Matrix<f32>,
    frame_vehicle_from_global: Rigid3<Vehicle, Global>,
    columns: Vec<Option<CachedPose>>,
}

/// A pixel's pose-image values and the transform they give.
type CachedPose = ([f32; 6], Rigid3<Vehicle, Vehicle>);

impl<'a> PoseCache<'a> {
    fn new(pose: &'a Matrix<f32>, frame_vehicle_from_global: Rigid3<Vehicle, Global>, width: usize) -> Self {
        Self { pose, frame_vehicle_from_global, columns: vec![None; width] }
    }

    /// The frame's vehicle frame from the vehicle frame when pixel (row, col) was measured.
    fn at(&mut self, row: usize, col: usize) -> Rigid3<Vehicle, Vehicle> {
        let values: [f32; 6] = std::array::from_fn(|c| self.pose.at(row, col, c));
        match &self.columns[col] {
            Some((v, t)) if *v == values => *t,
            _ => {
                let t = self.frame_vehicle_from_global * pixel_pose(&values);
                self.columns[col] = Some((values, t));
                t
            }
        }
    }
}

fn decode_return_with<T>(
    src: &ReturnSource<'_>,
    with_projections: bool,
    out: &mut Vec<T>,
    make: impl Fn(&Decoded<'_>) -> T,
) -> Result<(), LidarError> {
    let (calibration, range_image, return_index) = (src.calibration, src.range_image, src.return_index);
    let err =
        |message: String| LidarError { laser: calibration.name, return_number: return_index + 1, message };
    let ri = range_image.range_image.unpack(4).map_err(err)?;
    let (h, w) = (ri.dims[0], ri.dims[1]);
    if h > usize::from(u16::MAX) || w > usize::from(u16::MAX) {
        return Err(err(format!("range image {h}x{w} is too large")));
    }
    let cp = match &range_image.camera_projection {
        Some(packed) if with_projections => Some(packed.unpack(6).map_err(err)?),
        _ => None,
    };
    if let Some(cp) = &cp
        && (cp.dims[0], cp.dims[1]) != (h, w)
    {
        return Err(err(format!("camera projection {:?} does not match range image {h}x{w}", cp.dims)));
    }
    if let Some(p) = src.pose_image
        && (p.dims[0], p.dims[1]) != (h, w)
    {
        return Err(err(format!("pose image {:?} does not match range image {h}x{w}", p.dims)));
    }
    let valid = |range: f32| range > 0.0 && range.is_finite();
    out.reserve(ri.data.iter().step_by(4).filter(|r| valid(**r)).count());
    let inclinations = calibration.row_inclinations(h).map_err(err)?;
    let azimuths = calibration.column_azimuths(w);
    let az_trig: Vec<(f64, f64)> = azimuths.iter().map(|a| a.sin_cos()).collect();
    let vehicle_from_sensor = calibration.vehicle_from_sensor;
    let mut poses = src.pose_image.map(|p| PoseCache::new(p, *src.frame_vehicle_from_global, w));
    for (row, incl) in inclinations.iter().enumerate() {
        let (sin_i, cos_i) = incl.sin_cos();
        for (col, (sin_a, cos_a)) in az_trig.iter().enumerate() {
            let range = ri.at(row, col, 0);
            if !valid(range) {
                continue;
            }
            let r = f64::from(range);
            let p_sensor = Point3::<LidarSensor>::new(r * cos_i * cos_a, r * cos_i * sin_a, r * sin_i);
            let p_vehicle = vehicle_from_sensor * p_sensor;
            let position = match &mut poses {
                Some(cache) => cache.at(row, col) * p_vehicle,
                None => p_vehicle,
            };
            out.push(make(&Decoded {
                row,
                col,
                position,
                range_image: &ri,
                projections: cp.as_deref(),
                laser: calibration.name,
                return_index,
            }));
        }
    }
    Ok(())
}

/// All points of a frame: every LiDAR (TOP first), both returns, row-major within each.
pub fn point_cloud(frame: &crate::RingFrame) -> Result<Vec<LidarPoint>, LidarError> {
    decode_points(frame, true, lidar_point)
}

/// The same points as [`point_cloud`] without their camera-projection channels (which are then
/// not inflated): the fast path for stages that need positions only.
pub fn point_cloud_without_projections(frame: &crate::RingFrame) -> Result<Vec<LidarPoint>, LidarError> {
    decode_points(frame, false, lidar_point)
}

/// Only the vehicle-frame positions of [`point_cloud`]'s points, in the same order (24 bytes a
/// point instead of a whole [`LidarPoint`]).
pub fn point_positions(frame: &crate::RingFrame) -> Result<Vec<Point3<Vehicle>>, LidarError> {
    decode_points(frame, false, |d| d.position)
}

fn decode_points<T>(
    frame: &crate::RingFrame,
    with_projections: bool,
    make: impl Fn(&Decoded<'_>) -> T + Copy,
) -> Result<Vec<T>, LidarError> {
    let mut out = Vec::new();
    let vehicle_from_global = frame.global_from_vehicle.inverse();
    for (name, scan) in &frame.lidar_scans {
        let Some(calibration) = frame.lidar_calibrations.get(name) else {
            return Err(LidarError { laser: *name, return_number: 1, message: "no calibration".into() });
        };
        // The pose image lives on the first return only; the second reuses it.
        let pose_image = match scan.returns[0].as_ref().and_then(|r| r.pose.as_ref()) {
            Some(packed) => Some(packed.unpack(6).map_err(|message| LidarError {
                laser: *name,
                return_number: 1,
                message: format!("pose image: {message}"),
            })?),
            None => None,
        };
        for (i, ri) in scan.returns.iter().enumerate() {
            if let Some(range_image) = ri {
                let src = ReturnSource {
                    calibration,
                    range_image,
                    pose_image: pose_image.as_deref(),
                    frame_vehicle_from_global: &vehicle_from_global,
                    return_index: i as u8,
                };
                decode_return_with(&src, with_projections, &mut out, make)?;
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use proptest::prelude::*;

    fn matrix(data: Vec<f32>, dims: Option<Vec<i32>>) -> proto::MatrixFloat {
        proto::MatrixFloat { data, shape: dims.map(|dims| proto::MatrixShape { dims }) }
    }

    proptest! {
        /// Messages as Waymo writes them, concatenated (fields repeat), with unknown fields, and
        /// then cut or with a byte changed: the fast parser agrees with prost on every one.
        #[test]
        fn matrix_floats_parse_as_prost_parses_them(
            data in prop::collection::vec(any::<f32>(), 0..40),
            dims in prop::option::of(prop::collection::vec(-3i32..100, 0..4)),
            more in prop::collection::vec(any::<f32>(), 0..5),
            unknown in prop::collection::vec(any::<u8>(), 0..6),
            cut in any::<prop::sample::Index>(),
            flip in any::<prop::sample::Index>(),
            flip_to in any::<u8>(),
        ) {
            let mut bytes = matrix(data, dims).encode_to_vec();
            bytes.extend(matrix(more, Some(vec![7])).encode_to_vec());
            // An unknown length-delimited field (tag 9) and an unknown varint (tag 10).
            bytes.extend([9 << 3 | 2, unknown.len() as u8]);
            bytes.extend(&unknown);
            bytes.extend([10 << 3, 0x96, 0x01]);
            let same = |b: &[u8]| match (parse_matrix_float(b), proto::MatrixFloat::decode(b)) {
                (Ok(x), Ok(y)) => x.data.iter().map(|v| v.to_bits()).eq(y.data.iter().map(|v| v.to_bits()))
                    && x.shape == y.shape,
                (Err(_), Err(_)) => true,
                _ => false,
            };
            prop_assert!(same(&bytes));
            prop_assert!(parse_matrix_float_fast(&bytes).is_some());
            prop_assert!(same(&bytes[..cut.index(bytes.len() + 1)]));
            let mut changed = bytes.clone();
            if !changed.is_empty() {
                let i = flip.index(changed.len());
                changed[i] = flip_to;
            }
            prop_assert!(same(&changed));
        }
    }

    #[test]
    fn unpacked_values_and_groups_go_to_prost() {
        // data as one unpacked fixed32 (field 1, wire type 5), then a group (field 3).
        let mut bytes = vec![1 << 3 | 5];
        bytes.extend(1.5f32.to_le_bytes());
        assert!(parse_matrix_float_fast(&bytes).is_none());
        assert_eq!(parse_matrix_float(&bytes).unwrap().data, [1.5]);
        let group = [3 << 3 | 3, 3 << 3 | 4];
        assert!(parse_matrix_float_fast(&group).is_none());
        assert_eq!(parse_matrix_float(&group).is_ok(), proto::MatrixFloat::decode(&group[..]).is_ok());
        // A shape holding groups nested 100 deep: past prost's recursion limit counted from the
        // matrix (a review found the fast path counting from the shape, and accepting it).
        let mut deep = vec![2 << 3 | 2, 0xC8, 0x01];
        deep.extend([3 << 3 | 3; 100]);
        deep.extend([3 << 3 | 4; 100]);
        assert!(proto::MatrixFloat::decode(&deep[..]).is_err());
        assert!(parse_matrix_float(&deep).is_err());
    }
}
