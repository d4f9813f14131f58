//! The renderer: one ray per pixel through the camera model (distortion included), nearest hit
//! over the ground plane and every primitive, shaded albedo, optical-axis depth and instance id.
//!
//! Culling is generic over lenses: the image is cut into 16×16-pixel tiles, each tile's rays are
//! bounded by a cone, and only primitives whose bounding sphere meets the cone are tested.

use crate::shapes::{Primitive, Shape};
use crate::texture::{albedo, ground_albedo, sky};
use crate::world::PlacedObject;
use glam::{DVec3, Vec3};
use rayon::prelude::*;
use ringaug_core::{CameraName, CameraRgbd};
use ringaug_geometry::{CameraModel, PinholeCamera, Pixel, Rigid3, Vehicle, WaymoCameraModel, World};

/// A camera model seen as a bundle of rays in the vehicle frame (its image size is the
/// [`CameraModel`]'s).
pub trait Lens: CameraModel + Sync {
    /// Unit direction (vehicle frame) of the ray through the centre of pixel (col, row).
    fn direction(&self, col: u32, row: u32) -> DVec3;
    /// Camera centre in the vehicle frame.
    fn origin(&self) -> DVec3;
    /// Unit optical axis in the vehicle frame (depth is measured along it).
    fn axis(&self) -> DVec3;
}

impl Lens for WaymoCameraModel {
    fn direction(&self, col: u32, row: u32) -> DVec3 {
        let d = self.ray_direction(Pixel::new(f64::from(col) + 0.5, f64::from(row) + 0.5));
        (self.vehicle_from_camera * d).coords.normalize()
    }
    fn origin(&self) -> DVec3 {
        self.vehicle_from_camera.translation()
    }
    fn axis(&self) -> DVec3 {
        self.vehicle_from_camera.rotation().x_axis
    }
}

impl Lens for PinholeCamera {
    fn direction(&self, col: u32, row: u32) -> DVec3 {
        let p = self.unproject(Pixel::new(f64::from(col) + 0.5, f64::from(row) + 0.5), 1.0);
        self.vehicle_from_camera.rotation().mul_vec3(p.coords).normalize()
    }
    fn origin(&self) -> DVec3 {
        self.vehicle_from_camera.translation()
    }
    fn axis(&self) -> DVec3 {
        self.vehicle_from_camera.rotation().z_axis
    }
}

/// Scene geometry ready to be ray cast: scenery plus the given objects, flattened into
/// primitives in the world frame, on the ground plane z = 0.
#[derive(Clone, Debug)]
pub struct SceneGeometry {
    /// All primitives.
    pub primitives: Vec<Primitive>,
    /// Ground texture seed.
    pub ground_seed: u64,
}

impl SceneGeometry {
    /// Scenery plus `objects`.
    pub fn new(statics: &[Primitive], objects: &[PlacedObject], ground_seed: u64) -> Self {
        let mut primitives = statics.to_vec();
        for o in objects {
            primitives.extend(o.parts());
        }
        Self { primitives, ground_seed }
    }
}

impl SceneGeometry {
    /// Distance from a world point to the nearest surface (ground or primitive).
    pub fn surface_distance(&self, p: DVec3) -> f64 {
        self.primitives.iter().map(|q| q.surface_distance(p)).fold(p.z.abs(), f64::min)
    }
}

/// What a ray hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceHit {
    /// Ray parameter (m along the unit direction).
    pub t: f64,
    /// Index into [`SceneGeometry::primitives`], `None` for the ground.
    pub primitive: Option<usize>,
}

/// Nearest hit of the ray among the ground and `candidates` (indices into the scene), beyond `t_min`.
pub fn cast(
    scene: &SceneGeometry,
    candidates: &[u32],
    origin: DVec3,
    dir: DVec3,
    t_min: f64,
) -> Option<SurfaceHit> {
    let mut best: Option<SurfaceHit> = None;
    if dir.z < -1e-12 {
        let t = -origin.z / dir.z;
        if t > t_min {
            best = Some(SurfaceHit { t, primitive: None });
        }
    }
    for &i in candidates {
        let p = &scene.primitives[i as usize];
        if let Some(h) = p.intersect(origin, dir, t_min)
            && best.is_none_or(|b| h.t < b.t)
        {
            best = Some(SurfaceHit { t: h.t, primitive: Some(i as usize) });
        }
    }
    best
}

/// Primitives whose bounding sphere meets the cone (apex, unit axis, half-angle).
pub fn cone_candidates(
    scene: &SceneGeometry,
    apex: DVec3,
    axis: DVec3,
    half_angle: f64,
    margin_m: f64,
) -> Vec<u32> {
    let cos_half = half_angle.cos();
    let sin_half = half_angle.sin();
    scene
        .primitives
        .iter()
        .enumerate()
        .filter(|(_, p)| {
            let (c, r) = p.bounding_sphere();
            let r = r + margin_m;
            let v = c - apex;
            let along = v.dot(axis);
            let dist2 = v.length_squared();
            if dist2 <= r * r {
                return true;
            }
            // Distance from the sphere centre to the cone surface (standard sphere–cone test).
            let perp = (dist2 - along * along).max(0.0).sqrt();
            along * sin_half + r >= 0.0 && perp * cos_half - along * sin_half <= r
        })
        .map(|(i, _)| i as u32)
        .collect()
}

/// Shaded colour of a hit (linear RGB in [0, 1]).
pub fn shade(scene: &SceneGeometry, hit: &SurfaceHit, origin: DVec3, dir: DVec3) -> Vec3 {
    let sun = DVec3::new(0.35, 0.25, 0.9).normalize();
    let p = origin + dir * hit.t;
    let (colour, normal) = match hit.primitive {
        None => (ground_albedo(p.x, p.y, scene.ground_seed), DVec3::Z),
        Some(i) => {
            let prim = &scene.primitives[i];
            let local = prim.local_point(p);
            let (half, n_local) = match prim.shape {
                Shape::Cuboid { half } => (half, cuboid_normal(local, half)),
                Shape::Sphere { radius } => (DVec3::ZERO, local / radius),
            };
            (albedo(prim.material, prim.seed, local, n_local, half), prim.dir_to_world(n_local))
        }
    };
    let light = 0.55 + 0.45 * normal.dot(sun).max(0.0) as f32;
    let fog = (-(hit.t / 450.0)).exp() as f32;
    (colour * light) * fog + sky(dir) * (1.0 - fog)
}

fn cuboid_normal(local: DVec3, half: DVec3) -> DVec3 {
    let r = local / half.max(DVec3::splat(1e-9));
    let a = r.abs();
    if a.x >= a.y && a.x >= a.z {
        DVec3::new(r.x.signum(), 0.0, 0.0)
    } else if a.y >= a.z {
        DVec3::new(0.0, r.y.signum(), 0.0)
    } else {
        DVec3::new(0.0, 0.0, r.z.signum())
    }
}

const TILE: u32 = 16;

/// One tile's pixels: tile x, tile y, and (colour, depth, instance) in row-major order.
type TilePixels = (u32, u32, Vec<([u8; 3], f32, u16)>);

fn to_srgb8(c: Vec3) -> [u8; 3] {
    let f = |v: f32| (v.clamp(0.0, 1.0).powf(1.0 / 2.2) * 255.0 + 0.5) as u8;
    [f(c.x), f(c.y), f(c.z)]
}

/// Render `scene` through camera `name`'s `lens` from the vehicle pose `world_from_vehicle`:
/// sRGB8, depth along the optical axis (m; 0 where the ray hits nothing, the sky) and the id of
/// the movable object seen (0 = scenery, ground or sky), every pixel observed.
pub fn render<L: Lens + Clone>(
    scene: &SceneGeometry,
    name: CameraName,
    lens: &L,
    world_from_vehicle: &Rigid3<World, Vehicle>,
) -> CameraRgbd<L> {
    let (w, h) = lens.size_px();
    let rot = world_from_vehicle.rotation();
    let origin =
        world_from_vehicle.transform_point(ringaug_geometry::Point3::from_coords(lens.origin())).coords;
    let axis = rot * lens.axis();
    let tiles_x = w.div_ceil(TILE);
    let tiles_y = h.div_ceil(TILE);
    let tiles: Vec<(u32, u32)> = (0..tiles_y).flat_map(|ty| (0..tiles_x).map(move |tx| (tx, ty))).collect();
    let rendered: Vec<TilePixels> = tiles
        .par_iter()
        .map(|&(tx, ty)| {
            let (x0, y0) = (tx * TILE, ty * TILE);
            let (x1, y1) = ((x0 + TILE).min(w), (y0 + TILE).min(h));
            let dirs: Vec<DVec3> = (y0..y1)
                .flat_map(|r| (x0..x1).map(move |c| (c, r)))
                .map(|(c, r)| rot * lens.direction(c, r))
                .collect();
            let mean = dirs.iter().copied().sum::<DVec3>().normalize_or(axis);
            let half = dirs.iter().map(|d| d.dot(mean).clamp(-1.0, 1.0).acos()).fold(0.0f64, f64::max) + 1e-3;
            let candidates = cone_candidates(scene, origin, mean, half, 0.01);
            let pixels = dirs
                .iter()
                .map(|&d| match cast(scene, &candidates, origin, d, 1e-3) {
                    Some(hit) => {
                        let depth = (d * hit.t).dot(axis) as f32;
                        let inst = hit.primitive.map_or(0, |i| scene.primitives[i].instance);
                        (to_srgb8(shade(scene, &hit, origin, d)), depth, inst)
                    }
                    None => (to_srgb8(sky(d)), 0.0, 0),
                })
                .collect();
            (tx, ty, pixels)
        })
        .collect();
    let n = (w as usize) * (h as usize);
    let mut out = CameraRgbd::new(name, lens.clone(), vec![0; n * 3], vec![0.0; n], vec![0; n]);
    for (tx, ty, pixels) in rendered {
        let (x0, y0) = (tx * TILE, ty * TILE);
        let (x1, y1) = ((x0 + TILE).min(w), (y0 + TILE).min(h));
        let mut k = 0;
        for r in y0..y1 {
            for c in x0..x1 {
                let i = (r * w + c) as usize;
                let (rgb, depth, inst) = pixels[k];
                out.rgb[i * 3..i * 3 + 3].copy_from_slice(&rgb);
                out.depth[i] = depth;
                out.ids[i] = inst;
                k += 1;
            }
        }
    }
    out
}
