//! LiDAR simulation: range images of the five Waymo LiDARs ray cast against the world.
//!
//! Each pixel's beam uses exactly the decoder's row inclinations and column azimuths. TOP sweeps
//! during the 0.1 s frame: column c fires at `t_start + (c + 0.5)/W · 0.1 s`, from where the ego
//! is at that instant, and its pose goes into the pose image; the four short-range LiDARs fire at
//! the frame pose time. Range noise is Gaussian; porous surfaces (foliage) give a second return
//! from what lies behind them.

use crate::render::{SceneGeometry, cast, cone_candidates};
use crate::rng::Rng;
use crate::texture::ground_albedo;
use glam::DVec3;
use ringaug_decode::lidar::{LidarCalibration, Matrix};
use ringaug_decode::{CameraName, LaserName};
use ringaug_geometry::{Global, Point3, Rigid3, Vehicle, WaymoCameraModel, World};

/// Sweep duration of TOP (s).
pub const SWEEP_S: f64 = 0.1;

/// One simulated LiDAR return, with its truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimulatedReturn {
    /// Range written (with noise), m.
    pub range: f32,
    /// World-frame point the written range describes.
    pub point_world: DVec3,
    /// Exact range of the surface along the beam (no noise), m.
    pub true_range: f64,
}

/// The range images of one LiDAR for one frame, plus per-pixel truth.
#[derive(Clone, Debug)]
pub struct SimulatedLidar {
    /// Which LiDAR.
    pub name: LaserName,
    /// First and second return [H, W, 4].
    pub returns: [Matrix<f32>; 2],
    /// Pose image [H, W, 6] (TOP only).
    pub pose: Option<Matrix<f32>>,
    /// Camera projections of the first and second return [H, W, 6].
    pub camera_projection: [Matrix<i32>; 2],
    /// Truth of every non-empty pixel: (return index, row, col, return).
    pub truth: Vec<(u8, u16, u16, SimulatedReturn)>,
}

/// Range noise standard deviation (m).
const RANGE_NOISE_M: f64 = 0.003;

fn euler_zyx(global_from_vehicle: &Rigid3<Global, Vehicle>) -> [f64; 3] {
    let r = global_from_vehicle.rotation();
    // R = Rz(yaw)·Ry(pitch)·Rx(roll): R20 = −sin(pitch), R21 = cos(pitch)·sin(roll), R22 = cos·cos.
    let yaw = r.x_axis.y.atan2(r.x_axis.x);
    let pitch = (-r.x_axis.z).clamp(-1.0, 1.0).asin();
    let roll = r.y_axis.z.atan2(r.z_axis.z);
    [roll, pitch, yaw]
}

/// Inputs of one LiDAR's simulation.
pub struct LidarSetup<'a> {
    /// Calibration (extrinsic, inclinations).
    pub calibration: &'a LidarCalibration,
    /// Range-image rows.
    pub height: usize,
    /// Range-image columns.
    pub width: usize,
    /// Maximum range (m).
    pub max_range_m: f64,
}

/// Cameras for the projection channels, in Waymo's order, with their frame-time poses.
pub struct ProjectionRig<'a> {
    /// Cameras (FRONT … SIDE_RIGHT).
    pub cameras: &'a [(CameraName, WaymoCameraModel)],
    /// Vehicle pose at the frame pose time.
    pub world_from_frame_vehicle: Rigid3<World, Vehicle>,
}

fn project_into_cameras(rig: &ProjectionRig<'_>, p_world: DVec3) -> [i32; 6] {
    let p_vehicle = rig.world_from_frame_vehicle.inverse() * Point3::<World>::from_coords(p_world);
    let mut out = [0i32; 6];
    let mut slot = 0;
    for (name, cam) in rig.cameras {
        if slot == 2 {
            break;
        }
        if let Some(px) = cam.project(p_vehicle)
            && cam.contains(px)
        {
            out[slot * 3..slot * 3 + 3].copy_from_slice(&[name.to_proto(), px.u as i32, px.v as i32]);
            slot += 1;
        }
    }
    out
}

/// Simulate one LiDAR. `world_from_vehicle_at(col)` is the ego pose when column `col` fired;
/// `pose_image` says whether to write it (TOP).
pub fn simulate(
    scene: &SceneGeometry,
    setup: &LidarSetup<'_>,
    world_from_vehicle_at: &(dyn Fn(usize) -> Rigid3<World, Vehicle> + Sync),
    global_from_world: &Rigid3<Global, World>,
    pose_image: bool,
    rig: &ProjectionRig<'_>,
    rng_seed: u64,
) -> Result<SimulatedLidar, String> {
    let (h, w) = (setup.height, setup.width);
    let incl = setup.calibration.row_inclinations(h)?;
    let az = setup.calibration.column_azimuths(w);
    let sensor = setup.calibration.vehicle_from_sensor;
    let mut ri = [vec![0f32; h * w * 4], vec![0f32; h * w * 4]];
    let mut cp = [vec![0i32; h * w * 6], vec![0i32; h * w * 6]];
    let mut pose = if pose_image { vec![0f32; h * w * 6] } else { Vec::new() };
    let mut truth = Vec::new();
    // Tiles of rows × columns share one candidate list, bounded by a cone around a 3×3 grid of
    // their beams (from the tile's middle pose; the margin covers TOP's motion within a tile).
    const ROWS: usize = 8;
    const COLS: usize = 25;
    for c0 in (0..w).step_by(COLS) {
        let c1 = (c0 + COLS).min(w);
        let poses: Vec<Rigid3<World, Vehicle>> = (c0..c1).map(world_from_vehicle_at).collect();
        if pose_image {
            for (k, pose_c) in poses.iter().enumerate() {
                let g = *global_from_world * *pose_c;
                let [roll, pitch, yaw] = euler_zyx(&g);
                let t = g.translation();
                let values = [roll, pitch, yaw, t.x, t.y, t.z].map(|v| v as f32);
                for row in 0..h {
                    let i = row * w + c0 + k;
                    pose[i * 6..i * 6 + 6].copy_from_slice(&values);
                }
            }
        }
        let mid_pose = poses[poses.len() / 2];
        let origin_mid = (mid_pose * sensor).translation();
        for r0 in (0..h).step_by(ROWS) {
            let r1 = (r0 + ROWS).min(h);
            let dirs: Vec<DVec3> = [r0, (r0 + r1 - 1) / 2, r1 - 1]
                .iter()
                .flat_map(|&r| {
                    [c0, (c0 + c1 - 1) / 2, c1 - 1].map(|c| beam(&mid_pose, &sensor, incl[r], az[c]))
                })
                .collect();
            let mean = dirs.iter().copied().sum::<DVec3>().normalize_or(DVec3::X);
            let half = dirs.iter().map(|d| d.dot(mean).clamp(-1.0, 1.0).acos()).fold(0.0f64, f64::max) + 0.02;
            let candidates = cone_candidates(scene, origin_mid, mean, half, 0.2);
            for (k, pose_c) in poses.iter().enumerate() {
                let col = c0 + k;
                let origin = (*pose_c * sensor).translation();
                for (row, &inc) in incl.iter().enumerate().take(r1).skip(r0) {
                    let dir = beam(pose_c, &sensor, inc, az[col]);
                    let i = row * w + col;
                    let mut rng = Rng::new(rng_seed, (i as u64) << 1);
                    let mut t_from = 0.05;
                    for ret in 0..2usize {
                        let Some(hit) = cast(scene, &candidates, origin, dir, t_from) else { break };
                        if hit.t > setup.max_range_m {
                            break;
                        }
                        let noisy = (hit.t + RANGE_NOISE_M * rng.normal()).max(0.01);
                        let point = origin + dir * noisy;
                        let (intensity, porous) = match hit.primitive {
                            None => {
                                let p = origin + dir * hit.t;
                                let a = ground_albedo(p.x, p.y, scene.ground_seed);
                                ((a.x + a.y + a.z) / 3.0 * 0.5, false)
                            }
                            Some(k) => {
                                let m = scene.primitives[k].material;
                                (m.intensity(), m.porous())
                            }
                        };
                        let scale = if ret == 0 { 1.0 } else { 0.4 };
                        let elongation = (0.05 + 0.1 * rng.f64()) as f32;
                        ri[ret][i * 4..i * 4 + 4].copy_from_slice(&[
                            noisy as f32,
                            intensity * scale,
                            elongation,
                            0.0,
                        ]);
                        cp[ret][i * 6..i * 6 + 6].copy_from_slice(&project_into_cameras(rig, point));
                        truth.push((
                            ret as u8,
                            row as u16,
                            col as u16,
                            SimulatedReturn { range: noisy as f32, point_world: point, true_range: hit.t },
                        ));
                        if !porous || !rng.chance(0.6) {
                            break;
                        }
                        t_from = hit.t + 0.4;
                    }
                }
            }
        }
    }
    truth.sort_by_key(|(ret, row, col, _)| (*ret, *row, *col));
    let m4 = |data| Matrix { dims: vec![h, w, 4], data };
    let m6 = |data| Matrix { dims: vec![h, w, 6], data };
    let [ri0, ri1] = ri;
    let [cp0, cp1] = cp;
    Ok(SimulatedLidar {
        name: setup.calibration.name,
        returns: [m4(ri0), m4(ri1)],
        pose: pose_image.then(|| Matrix { dims: vec![h, w, 6], data: pose }),
        camera_projection: [m6(cp0), m6(cp1)],
        truth,
    })
}

fn beam(
    world_from_vehicle: &Rigid3<World, Vehicle>,
    vehicle_from_sensor: &Rigid3<Vehicle, ringaug_geometry::LidarSensor>,
    incl: f64,
    az: f64,
) -> DVec3 {
    let (si, ci) = incl.sin_cos();
    let (sa, ca) = az.sin_cos();
    (world_from_vehicle.rotation() * vehicle_from_sensor.rotation()) * DVec3::new(ci * ca, ci * sa, si)
}
