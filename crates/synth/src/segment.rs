//! One synthetic segment: simulate every frame and write the TFRecord and the truth.

use crate::lidar::{LidarSetup, ProjectionRig, SWEEP_S, SimulatedLidar, simulate};
use crate::render::{SceneGeometry, render};
use crate::rig::SensorRig;
use crate::world::{PlacedObject, World};
use glam::DVec2;
use prost::Message;
use rayon::prelude::*;
use ringaug_core::CameraRgbd;
use ringaug_decode::encode::{
    EncodeError, PngLevel, depth_png, jpeg_rgb, png_gray8, png_gray16, png_rgb, write_atomic,
};
use ringaug_decode::lidar::{compress_matrix_float, compress_matrix_i32};
use ringaug_decode::{ObjectClass, RecordWriter, proto};
use ringaug_geometry::{
    Box3, PinholeCamera, Point3, Rigid3, Vector3, Vehicle, WaymoCameraModel, World as WorldFrame,
};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// What to generate.
#[derive(Clone, Debug)]
pub struct SynthConfig {
    /// Number of frames (10 Hz).
    pub frames: usize,
    /// Seed: the same seed gives the same bytes.
    pub seed: u64,
    /// Image scale relative to the real cameras (1920 px wide at 1.0).
    pub scale: f64,
    /// JPEG quality of the camera images.
    pub jpeg_quality: u8,
    /// Label objects whose centre is within this distance of the ego (m).
    pub label_range_m: f64,
    /// Write the truth folder beside the TFRecord.
    pub write_truth: bool,
}

impl Default for SynthConfig {
    fn default() -> Self {
        Self { frames: 20, seed: 1, scale: 0.5, jpeg_quality: 92, label_range_m: 80.0, write_truth: true }
    }
}

/// Why generation failed.
#[derive(Debug, thiserror::Error)]
pub enum SynthError {
    /// Writing a file failed.
    #[error("{path}: {source}", path = path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The configuration is unusable.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// Image encoding failed.
    #[error("encoding {what}: {message}")]
    Encode {
        /// What was being encoded.
        what: String,
        /// Why.
        message: String,
    },
}

/// Frame rate (Hz).
pub const FRAME_RATE_HZ: f64 = 10.0;
/// Unix time of frame 0 (s): an arbitrary, fixed date.
pub const START_UNIX_S: f64 = 1_700_000_000.0;
/// BEV truth grid: cells, cell size, and the height band that makes a cell an obstacle.
pub const BEV_CELLS: usize = 256;
/// BEV cell size (m).
pub const BEV_CELL_M: f64 = 0.4;
/// Obstacles count between these heights above the ground (m).
pub const BEV_OBSTACLE_BAND_M: (f64, f64) = (0.05, 2.5);

/// A labelled object in one frame, in the vehicle frame.
#[derive(Clone, Debug, Serialize)]
pub struct LabelTruth {
    /// Instance id in the masks.
    pub instance: u16,
    /// Tracking id (also `Label.id`).
    pub id: String,
    /// `vehicle`, `pedestrian`, `cyclist`.
    pub class: &'static str,
    /// `car`, `van`, `truck`, `pedestrian`, `cyclist`.
    pub kind: &'static str,
    /// Waymo box: centre x, y, z, length, width, height, heading (vehicle frame).
    pub box_waymo: [f64; 7],
    /// Velocity in the vehicle frame (m/s).
    pub speed: [f64; 3],
    /// LiDAR points (all sensors, both returns) inside the box.
    pub num_lidar_points_in_box: usize,
}

/// Everything simulated for one frame.
pub struct FrameSim {
    /// Index in the segment.
    pub index: usize,
    /// `Frame.timestamp_micros` (start of the TOP sweep).
    pub timestamp_micros: i64,
    /// Time of the frame pose (s since frame 0), mid-sweep.
    pub pose_time_s: f64,
    /// Ego pose at the pose time.
    pub world_from_vehicle: Rigid3<WorldFrame, Vehicle>,
    /// Objects at the pose time.
    pub objects: Vec<PlacedObject>,
    /// Per camera: the rendered image as written (through the distorted lens).
    pub images: Vec<CameraRgbd<WaymoCameraModel>>,
    /// LiDARs.
    pub lidars: Vec<SimulatedLidar>,
    /// Labels.
    pub labels: Vec<LabelTruth>,
}

/// Waymo-style segment name of a synthetic segment.
pub fn segment_name(cfg: &SynthConfig) -> String {
    format!("synth_{:016x}_{:04}_{:03}", cfg.seed, cfg.frames, (cfg.scale * 100.0).round() as u32)
}

fn box_in_vehicle(vehicle_from_world: &Rigid3<Vehicle, WorldFrame>, b: &Box3<WorldFrame>) -> Box3<Vehicle> {
    b.transformed(vehicle_from_world)
}

/// Simulate frame `index`: render the cameras, cast the LiDARs, build the labels.
pub fn simulate_frame(
    world: &World,
    rig: &SensorRig,
    cfg: &SynthConfig,
    index: usize,
) -> Result<FrameSim, SynthError> {
    let t_start = index as f64 / FRAME_RATE_HZ;
    let t_pose = t_start + SWEEP_S / 2.0;
    let objects = world.objects_at(t_pose);
    let scene = SceneGeometry::new(&world.statics, &objects, world.seed);
    let world_from_vehicle = world.world_from_vehicle(t_pose);
    let images: Vec<CameraRgbd<WaymoCameraModel>> =
        rig.cameras.iter().map(|(name, cam)| render(&scene, *name, cam, &world_from_vehicle)).collect();
    let projection =
        ProjectionRig { cameras: rig.cameras.as_slice(), world_from_frame_vehicle: world_from_vehicle };
    let lidars = rig
        .lidars
        .par_iter()
        .map(|l| {
            let setup = LidarSetup {
                calibration: &l.calibration,
                height: l.height,
                width: l.width,
                max_range_m: l.max_range_m,
            };
            let top = l.calibration.name == ringaug_decode::LaserName::Top;
            let w = l.width as f64;
            let pose_at = |col: usize| {
                if top {
                    world.world_from_vehicle(t_start + (col as f64 + 0.5) / w * SWEEP_S)
                } else {
                    world_from_vehicle
                }
            };
            let seed = world.seed ^ ((index as u64) << 20) ^ (l.calibration.name.to_proto() as u64);
            simulate(&scene, &setup, &pose_at, &world.global_from_world, top, &projection, seed)
                .map_err(|e| SynthError::Config(format!("LiDAR {}: {e}", l.calibration.name)))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let vehicle_from_world = world_from_vehicle.inverse();
    let points: Vec<Point3<Vehicle>> = lidars
        .iter()
        .flat_map(|l| {
            l.truth
                .iter()
                .map(|(_, _, _, r)| vehicle_from_world * Point3::<WorldFrame>::from_coords(r.point_world))
        })
        .collect();
    let labels = objects
        .iter()
        .filter_map(|o| {
            let b = box_in_vehicle(&vehicle_from_world, &o.box3);
            if b.center.coords.truncate().length() > cfg.label_range_m {
                return None;
            }
            let v = vehicle_from_world * Vector3::<WorldFrame>::from_coords(o.velocity);
            let n = points.iter().filter(|p| b.contains(**p)).count();
            Some(LabelTruth {
                instance: o.instance,
                id: o.id.clone(),
                class: o.kind.class().as_str(),
                kind: o.kind.as_str(),
                box_waymo: b.to_waymo_array(),
                speed: v.coords.to_array(),
                num_lidar_points_in_box: n,
            })
        })
        .collect();
    Ok(FrameSim {
        index,
        timestamp_micros: ((START_UNIX_S + t_start) * 1e6).round() as i64,
        pose_time_s: t_pose,
        world_from_vehicle,
        objects,
        images,
        lidars,
        labels,
    })
}

fn transform_proto<D: ringaug_geometry::Frame, S: ringaug_geometry::Frame>(
    t: &Rigid3<D, S>,
) -> proto::Transform {
    proto::Transform { transform: t.to_row_major().to_vec() }
}

/// The `Frame` message of a simulated frame.
pub fn frame_proto(
    world: &World,
    rig: &SensorRig,
    cfg: &SynthConfig,
    sim: &FrameSim,
) -> Result<proto::Frame, SynthError> {
    let global_from_vehicle = world.global_from_world * sim.world_from_vehicle;
    let unix_pose = START_UNIX_S + sim.pose_time_s;
    let v = world.global_from_world.rotation() * world.ego_velocity();
    let images = sim
        .images
        .par_iter()
        .map(|img| {
            let name = img.name;
            Ok(proto::CameraImage {
                name: Some(name.to_proto()),
                image: Some(encoded(
                    jpeg_rgb(img.cam.width_px, img.cam.height_px, &img.rgb, cfg.jpeg_quality),
                    format!("camera {name}"),
                )?),
                pose: Some(transform_proto(&global_from_vehicle)),
                velocity: Some(proto::Velocity {
                    v_x: Some(v.x as f32),
                    v_y: Some(v.y as f32),
                    v_z: Some(v.z as f32),
                    w_x: Some(0.0),
                    w_y: Some(0.0),
                    w_z: Some(0.0),
                }),
                pose_timestamp: Some(unix_pose),
                shutter: Some(0.002),
                camera_trigger_time: Some(unix_pose - 0.001),
                camera_readout_done_time: Some(unix_pose + 0.001),
                camera_segmentation_label: None,
            })
        })
        .collect::<Result<Vec<_>, SynthError>>()?;
    let lasers = sim
        .lidars
        .iter()
        .map(|l| proto::Laser {
            name: Some(l.name.to_proto()),
            ri_return1: Some(proto::RangeImage {
                range_image_compressed: Some(compress_matrix_float(&l.returns[0])),
                camera_projection_compressed: Some(compress_matrix_i32(&l.camera_projection[0])),
                range_image_pose_compressed: l.pose.as_ref().map(compress_matrix_float),
                ..Default::default()
            }),
            ri_return2: Some(proto::RangeImage {
                range_image_compressed: Some(compress_matrix_float(&l.returns[1])),
                camera_projection_compressed: Some(compress_matrix_i32(&l.camera_projection[1])),
                ..Default::default()
            }),
        })
        .collect();
    let laser_labels = sim
        .labels
        .iter()
        .map(|l| {
            let [x, y, z, len, w, h, heading] = l.box_waymo;
            let class = match l.class {
                "vehicle" => ObjectClass::Vehicle,
                "pedestrian" => ObjectClass::Pedestrian,
                _ => ObjectClass::Cyclist,
            };
            proto::Label {
                r#box: Some(proto::LabelBox {
                    center_x: Some(x),
                    center_y: Some(y),
                    center_z: Some(z),
                    width: Some(w),
                    length: Some(len),
                    height: Some(h),
                    heading: Some(heading),
                }),
                metadata: Some(proto::LabelMetadata {
                    speed_x: Some(l.speed[0]),
                    speed_y: Some(l.speed[1]),
                    speed_z: Some(l.speed[2]),
                    accel_x: Some(0.0),
                    accel_y: Some(0.0),
                    accel_z: Some(0.0),
                }),
                r#type: Some(class.to_proto()),
                id: Some(l.id.clone()),
                detection_difficulty_level: (l.num_lidar_points_in_box <= 5).then_some(2),
                tracking_difficulty_level: (l.num_lidar_points_in_box <= 5).then_some(2),
                num_lidar_points_in_box: Some(i32::try_from(l.num_lidar_points_in_box).unwrap_or(i32::MAX)),
                ..Default::default()
            }
        })
        .collect();
    Ok(proto::Frame {
        context: Some(context(rig, cfg)),
        timestamp_micros: Some(sim.timestamp_micros),
        pose: Some(transform_proto(&global_from_vehicle)),
        images,
        lasers,
        laser_labels,
        ..Default::default()
    })
}

fn context(rig: &SensorRig, cfg: &SynthConfig) -> proto::Context {
    proto::Context {
        name: Some(segment_name(cfg)),
        camera_calibrations: rig
            .cameras
            .iter()
            .map(|(name, cam)| proto::CameraCalibration {
                name: Some(name.to_proto()),
                intrinsic: cam.intrinsics.to_waymo().to_vec(),
                extrinsic: Some(transform_proto(&cam.vehicle_from_camera)),
                width: Some(i32::try_from(cam.width_px).unwrap_or(i32::MAX)),
                height: Some(i32::try_from(cam.height_px).unwrap_or(i32::MAX)),
                rolling_shutter_direction: Some(5),
            })
            .collect(),
        laser_calibrations: rig
            .lidars
            .iter()
            .map(|l| proto::LaserCalibration {
                name: Some(l.calibration.name.to_proto()),
                beam_inclinations: l.calibration.beam_inclinations.clone(),
                beam_inclination_min: Some(l.calibration.beam_inclination_min),
                beam_inclination_max: Some(l.calibration.beam_inclination_max),
                extrinsic: Some(transform_proto(&l.calibration.vehicle_from_sensor)),
            })
            .collect(),
        stats: Some(proto::Stats {
            time_of_day: Some("Day".into()),
            location: Some("location_synthetic".into()),
            weather: Some("sunny".into()),
            ..Default::default()
        }),
    }
}

/// Truth BEV occupancy around the ego: row 0 is the front (x = +51.2 m), column 0 the left
/// (y = +51.2 m). 0 = free ground, 1 = static obstacle, 2 = movable object (its box footprint).
/// A cell is marked when any of its 3×3 sample points is inside an obstacle.
pub fn bev_occupancy(
    world: &World,
    objects: &[PlacedObject],
    world_from_vehicle: &Rigid3<WorldFrame, Vehicle>,
) -> Vec<u8> {
    let n = BEV_CELLS;
    let half = n as f64 * BEV_CELL_M / 2.0;
    let (z0, z1) = BEV_OBSTACLE_BAND_M;
    // Only what can reach the grid (half-diagonal 72.4 m) is tested.
    let ego = world_from_vehicle.translation().truncate();
    let reach = half * std::f64::consts::SQRT_2 + 1.0;
    let boxes: Vec<Box3<WorldFrame>> = objects
        .iter()
        .map(|o| o.box3)
        .filter(|b| (b.center.coords.truncate() - ego).length() < reach + b.length.hypot(b.width))
        .collect();
    let statics: Vec<&crate::shapes::Primitive> = world
        .statics
        .iter()
        .filter(|p| {
            let (c, r) = p.bounding_sphere();
            (c.truncate() - ego).length() < reach + r
        })
        .collect();
    (0..n * n)
        .into_par_iter()
        .map(|i| {
            let (r, c) = (i / n, i % n);
            let mut value = 0u8;
            for (sr, sc) in [
                (0.5, 0.5),
                (0.1, 0.1),
                (0.1, 0.9),
                (0.9, 0.1),
                (0.9, 0.9),
                (0.5, 0.1),
                (0.5, 0.9),
                (0.1, 0.5),
                (0.9, 0.5),
            ] {
                let x = half - (r as f64 + sr) * BEV_CELL_M;
                let y = half - (c as f64 + sc) * BEV_CELL_M;
                let p = (*world_from_vehicle * Point3::<Vehicle>::new(x, y, 0.0)).coords;
                let xy = DVec2::new(p.x, p.y);
                if boxes.iter().any(|b| b.contains(Point3::new(p.x, p.y, b.center.z()))) {
                    return 2;
                }
                if value == 0 && statics.iter().any(|s| s.occupies_column(xy, z0, z1)) {
                    value = 1;
                }
            }
            value
        })
        .collect()
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), SynthError> {
    write_atomic(path, bytes).map_err(|source| SynthError::Io { path: path.to_path_buf(), source })
}

fn encoded(r: Result<Vec<u8>, EncodeError>, what: impl std::fmt::Display) -> Result<Vec<u8>, SynthError> {
    r.map_err(|e| SynthError::Encode { what: what.to_string(), message: e.to_string() })
}

fn write_frame_truth(dir: &Path, world: &World, rig: &SensorRig, sim: &FrameSim) -> Result<(), SynthError> {
    std::fs::create_dir_all(dir).map_err(|source| SynthError::Io { path: dir.to_path_buf(), source })?;
    let empty = SceneGeometry::new(&world.statics, &[], world.seed);
    let full = SceneGeometry::new(&world.statics, &sim.objects, world.seed);
    let cameras: Vec<_> = rig.cameras.iter().zip(&sim.images).collect();
    cameras.par_iter().try_for_each(|((name, cam), img)| -> Result<(), SynthError> {
        let (w, h) = (img.cam.width_px, img.cam.height_px);
        let p = |suffix: &str| dir.join(format!("{name}_{suffix}.png"));
        write(&p("depth"), &encoded(depth_png(w, h, &img.depth, PngLevel::Fast), p("depth").display())?)?;
        write(
            &p("instance"),
            &encoded(png_gray16(w, h, &img.ids, PngLevel::Fast), p("instance").display())?,
        )?;
        let pinhole = PinholeCamera::from_waymo(cam);
        let rect = render(&full, *name, &pinhole, &sim.world_from_vehicle);
        write(&p("rect_rgb"), &encoded(png_rgb(w, h, &rect.rgb, PngLevel::Fast), p("rect_rgb").display())?)?;
        write(
            &p("rect_depth"),
            &encoded(depth_png(w, h, &rect.depth, PngLevel::Fast), p("rect_depth").display())?,
        )?;
        write(
            &p("rect_instance"),
            &encoded(png_gray16(w, h, &rect.ids, PngLevel::Fast), p("rect_instance").display())?,
        )?;
        let e = render(&empty, *name, cam, &sim.world_from_vehicle);
        write(&p("empty_rgb"), &encoded(png_rgb(w, h, &e.rgb, PngLevel::Fast), p("empty_rgb").display())?)?;
        write(
            &p("empty_depth"),
            &encoded(depth_png(w, h, &e.depth, PngLevel::Fast), p("empty_depth").display())?,
        )?;
        Ok(())
    })?;
    let bev = bev_occupancy(world, &sim.objects, &sim.world_from_vehicle);
    let path = dir.join("bev_occupancy.png");
    write(
        &path,
        &encoded(png_gray8(BEV_CELLS as u32, BEV_CELLS as u32, &bev, PngLevel::Fast), path.display())?,
    )?;
    Ok(())
}

#[derive(Serialize)]
struct FrameJson<'a> {
    index: usize,
    timestamp_micros: i64,
    pose_time_s: f64,
    world_from_vehicle: [[f64; 4]; 4],
    labels: &'a [LabelTruth],
}

#[derive(Serialize)]
struct SegmentJson<'a> {
    segment: String,
    seed: u64,
    frames: usize,
    scale: f64,
    frame_rate_hz: f64,
    global_from_world: [[f64; 4]; 4],
    ground_plane_world: [f64; 4],
    depth_png_scale: f64,
    bev: serde_json::Value,
    frame_list: Vec<FrameJson<'a>>,
}

/// What was written.
#[derive(Clone, Debug)]
pub struct SegmentOutput {
    /// The TFRecord.
    pub tfrecord: PathBuf,
    /// The truth folder (if written).
    pub truth_dir: Option<PathBuf>,
    /// Frames written.
    pub frames: usize,
    /// Labels over all frames.
    pub labels: usize,
    /// LiDAR points over all frames.
    pub lidar_points: usize,
}

/// Generate a segment into `out_dir`: `<segment>.tfrecord` and, unless disabled, the truth
/// folder `<segment>.truth/` (layout in the crate docs). Every file is written atomically.
pub fn generate_segment(out_dir: &Path, cfg: &SynthConfig) -> Result<SegmentOutput, SynthError> {
    if cfg.frames == 0 || cfg.frames > 10_000 {
        return Err(SynthError::Config(format!("frames must be in 1..=10000, got {}", cfg.frames)));
    }
    let rig = SensorRig::waymo_sample(cfg.scale).map_err(|e| SynthError::Config(e.to_string()))?;
    let world = World::generate(cfg.seed, cfg.frames as f64 / FRAME_RATE_HZ);
    std::fs::create_dir_all(out_dir)
        .map_err(|source| SynthError::Io { path: out_dir.to_path_buf(), source })?;
    let name = segment_name(cfg);
    let tfrecord = out_dir.join(format!("{name}.tfrecord"));
    let truth_dir = cfg.write_truth.then(|| out_dir.join(format!("{name}.truth")));
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| SynthError::Io { path, source }
    };
    let file = ringaug_decode::AtomicFile::create(&tfrecord).map_err(io(&tfrecord))?;
    let mut writer = RecordWriter::new(file);
    let mut frames_json = Vec::new();
    let mut sims_labels = Vec::new();
    let mut lidar_points = 0;
    for index in 0..cfg.frames {
        let sim = simulate_frame(&world, &rig, cfg, index)?;
        let frame = frame_proto(&world, &rig, cfg, &sim)?;
        writer.write(&frame.encode_to_vec()).map_err(io(&tfrecord))?;
        if let Some(dir) = &truth_dir {
            write_frame_truth(&dir.join(format!("frame_{index:04}")), &world, &rig, &sim)?;
        }
        lidar_points += sim.lidars.iter().map(|l| l.truth.len()).sum::<usize>();
        frames_json.push((
            sim.index,
            sim.timestamp_micros,
            sim.pose_time_s,
            sim.world_from_vehicle.to_rows(),
        ));
        sims_labels.push(sim.labels);
    }
    writer.into_inner().map_err(io(&tfrecord))?.commit().map_err(io(&tfrecord))?;
    let labels = sims_labels.iter().map(Vec::len).sum();
    if let Some(dir) = &truth_dir {
        let doc = SegmentJson {
            segment: name,
            seed: cfg.seed,
            frames: cfg.frames,
            scale: cfg.scale,
            frame_rate_hz: FRAME_RATE_HZ,
            global_from_world: world.global_from_world.to_rows(),
            ground_plane_world: [0.0, 0.0, 1.0, 0.0],
            depth_png_scale: 256.0,
            bev: serde_json::json!({
                "cells": BEV_CELLS, "cell_m": BEV_CELL_M,
                "obstacle_band_m": [BEV_OBSTACLE_BAND_M.0, BEV_OBSTACLE_BAND_M.1],
                "values": {"0": "free ground", "1": "static obstacle", "2": "movable object"},
                "row0": "front (x = +51.2 m)", "col0": "left (y = +51.2 m)"
            }),
            frame_list: frames_json
                .iter()
                .zip(&sims_labels)
                .map(|((index, ts, t, pose), labels)| FrameJson {
                    index: *index,
                    timestamp_micros: *ts,
                    pose_time_s: *t,
                    world_from_vehicle: *pose,
                    labels,
                })
                .collect(),
        };
        let path = dir.join("segment.json");
        let text = serde_json::to_vec_pretty(&doc)
            .map_err(|e| SynthError::Encode { what: "segment.json".into(), message: e.to_string() })?;
        write(&path, &text)?;
    }
    Ok(SegmentOutput { tfrecord, truth_dir, frames: cfg.frames, labels, lidar_points })
}
