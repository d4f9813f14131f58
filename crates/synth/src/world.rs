//! The procedural street: ground, lanes, sidewalks, buildings, poles, trees, and movable objects
//! that keep to lanes, so that nothing ever overlaps.
//!
//! The *world frame* has the ground at z = 0 and the road along +x, centred on y = 0:
//!
//! | |y| (m)      | what                                                              |
//! |--------------|-------------------------------------------------------------------|
//! | 0 – 3.5      | inner lanes: the ego's (y = −1.75, +x) and oncoming traffic (y = +1.75) |
//! | 3.5 – 7      | outer lanes: parked vehicles                                      |
//! | 7 – 8.5      | bike lanes: cyclists riding with the traffic on their side        |
//! | 8.5 – 12.5   | sidewalks: poles and trees at 8.8, pedestrians at 9.6, 10.7, 11.7  |
//! | ≥ 12.5       | building fronts with gaps (bushes in the gaps)                    |
//!
//! Objects in one lane share one speed, and are spaced at least a gap apart, so they never
//! overlap at any time. `global_from_world` tilts the site (a gentle grade) and places it far from
//! the global origin, as Waymo's global frame is; the ego's suspension pitches, rolls and heaves
//! a little, so in the vehicle frame the ground is close to, but not exactly, z = 0.

use crate::rng::Rng;
use crate::shapes::{Primitive, Shape};
use crate::texture::Material;
use glam::{DMat3, DVec3};
use ringaug_decode::ObjectClass;
use ringaug_geometry::{Box3, Global, Point3, Rigid3, Vehicle, World as WorldFrame};

/// The kind of a movable object, which fixes its class, size range and parts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObjectKind {
    /// A passenger car.
    Car,
    /// A van.
    Van,
    /// A box truck.
    Truck,
    /// A pedestrian.
    Pedestrian,
    /// A person on a bicycle.
    Cyclist,
}

impl ObjectKind {
    /// Waymo class.
    pub fn class(self) -> ObjectClass {
        match self {
            Self::Car | Self::Van | Self::Truck => ObjectClass::Vehicle,
            Self::Pedestrian => ObjectClass::Pedestrian,
            Self::Cyclist => ObjectClass::Cyclist,
        }
    }

    /// Lower-case name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Car => "car",
            Self::Van => "van",
            Self::Truck => "truck",
            Self::Pedestrian => "pedestrian",
            Self::Cyclist => "cyclist",
        }
    }

    fn draw_size(self, rng: &mut Rng) -> (f64, f64, f64) {
        match self {
            Self::Car => (rng.range(4.1, 4.9), rng.range(1.75, 2.0), rng.range(1.42, 1.7)),
            Self::Van => (rng.range(5.0, 5.8), rng.range(1.95, 2.15), rng.range(1.9, 2.3)),
            Self::Truck => (rng.range(7.0, 9.0), rng.range(2.35, 2.5), rng.range(2.8, 3.4)),
            Self::Pedestrian => (rng.range(0.45, 0.7), rng.range(0.5, 0.8), rng.range(1.55, 1.9)),
            Self::Cyclist => (rng.range(1.6, 1.9), rng.range(0.55, 0.75), rng.range(1.6, 1.85)),
        }
    }
}

/// A movable object: it keeps its lane (y), heading and speed along x.
#[derive(Clone, Debug, PartialEq)]
pub struct Mover {
    /// 22-character tracking id, stable across frames.
    pub id: String,
    /// Instance number in truth masks (1-based).
    pub instance: u16,
    /// Kind.
    pub kind: ObjectKind,
    /// Texture seed.
    pub seed: u64,
    /// Length, width, height (m).
    pub size: (f64, f64, f64),
    /// x of the box centre at t = 0 (world frame).
    pub x0: f64,
    /// Lane position (world y).
    pub y: f64,
    /// Heading in the world frame (rad).
    pub heading: f64,
    /// Velocity along world x (m/s, signed).
    pub speed_x: f64,
}

/// A movable object at one instant, in the world frame. Rendering takes a list of these, so a
/// test can place any object anywhere.
#[derive(Clone, Debug, PartialEq)]
pub struct PlacedObject {
    /// Tracking id.
    pub id: String,
    /// Instance number in truth masks (≥ 1).
    pub instance: u16,
    /// Kind (class, parts).
    pub kind: ObjectKind,
    /// Texture seed.
    pub seed: u64,
    /// The labelled box in the world frame.
    pub box3: Box3<WorldFrame>,
    /// Velocity in the world frame (m/s).
    pub velocity: DVec3,
}

/// The ego vehicle's motion.
#[derive(Clone, Debug, PartialEq)]
pub struct Ego {
    /// x at t = 0.
    pub x0: f64,
    /// Lane (world y).
    pub y: f64,
    /// Speed along +x (m/s).
    pub speed: f64,
    /// Suspension phases (pitch, roll, heave).
    pub phases: [f64; 3],
}

/// The whole scene and its motion.
#[derive(Clone, Debug)]
pub struct World {
    /// Seed it was generated from.
    pub seed: u64,
    /// Scenery in the world frame.
    pub statics: Vec<Primitive>,
    /// Movable objects.
    pub movers: Vec<Mover>,
    /// The ego.
    pub ego: Ego,
    /// Places the world in Waymo's global frame.
    pub global_from_world: Rigid3<Global, WorldFrame>,
}

/// Suspension amplitudes: pitch and roll (rad), heave (m).
const PITCH_AMPLITUDE: f64 = 0.006;
const ROLL_AMPLITUDE: f64 = 0.004;
const HEAVE_AMPLITUDE: f64 = 0.02;

fn tracking_id(seed: u64, index: u64) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";
    let mut rng = Rng::new(seed, 0x1D00 + index);
    (0..22).map(|_| ALPHABET[(rng.next_u64() % 64) as usize] as char).collect()
}

fn cuboid(center: DVec3, half: DVec3, yaw: f64, material: Material, seed: u64, instance: u16) -> Primitive {
    Primitive { shape: Shape::Cuboid { half }, center, yaw, material, seed, instance }
}

fn sphere(center: DVec3, radius: f64, material: Material, seed: u64, instance: u16) -> Primitive {
    Primitive { shape: Shape::Sphere { radius }, center, yaw: 0.0, material, seed, instance }
}

impl World {
    /// Generate the street for a drive of `duration_s` seconds.
    pub fn generate(seed: u64, duration_s: f64) -> Self {
        let mut rng = Rng::new(seed, 1);
        let ego = Ego {
            x0: 0.0,
            y: -1.75,
            speed: rng.range(7.0, 10.0),
            phases: [rng.range(0.0, 6.3), rng.range(0.0, 6.3), rng.range(0.0, 6.3)],
        };
        let x_lo = ego.x0 - 90.0;
        let x_hi = ego.x0 + ego.speed * duration_s + 110.0;
        let statics = scenery(&mut Rng::new(seed, 2), x_lo, x_hi);
        let movers = movers(seed, &ego, x_lo, x_hi, duration_s);
        let yaw = rng.range(-3.1, 3.1);
        let grade = rng.range(-0.03, 0.03);
        let rotation = DMat3::from_rotation_z(yaw) * DMat3::from_rotation_y(-grade.atan());
        let translation =
            DVec3::new(rng.range(-6000.0, 6000.0), rng.range(-6000.0, 6000.0), rng.range(-150.0, 150.0));
        Self { seed, statics, movers, ego, global_from_world: Rigid3::from_parts(rotation, translation) }
    }

    /// The ego pose at time `t` (s).
    pub fn world_from_vehicle(&self, t: f64) -> Rigid3<WorldFrame, Vehicle> {
        let [p, r, h] = self.ego.phases;
        let pitch = PITCH_AMPLITUDE * (2.1 * t + p).sin();
        let roll = ROLL_AMPLITUDE * (1.7 * t + r).sin();
        let heave = HEAVE_AMPLITUDE * (2.6 * t + h).sin();
        let rotation = DMat3::from_rotation_y(pitch) * DMat3::from_rotation_x(roll);
        Rigid3::from_parts(rotation, DVec3::new(self.ego.x0 + self.ego.speed * t, self.ego.y, heave))
    }

    /// The ego's velocity in the world frame (m/s).
    pub fn ego_velocity(&self) -> DVec3 {
        DVec3::new(self.ego.speed, 0.0, 0.0)
    }

    /// Every movable object at time `t`.
    pub fn objects_at(&self, t: f64) -> Vec<PlacedObject> {
        self.movers
            .iter()
            .map(|m| {
                let (l, w, h) = m.size;
                PlacedObject {
                    id: m.id.clone(),
                    instance: m.instance,
                    kind: m.kind,
                    seed: m.seed,
                    box3: Box3 {
                        center: Point3::new(m.x0 + m.speed_x * t, m.y, h / 2.0),
                        length: l,
                        width: w,
                        height: h,
                        heading: m.heading,
                    },
                    velocity: DVec3::new(m.speed_x, 0.0, 0.0),
                }
            })
            .collect()
    }
}

impl PlacedObject {
    /// The object's geometry: parts (all inside its labelled box) in the world frame.
    pub fn parts(&self) -> Vec<Primitive> {
        let b = &self.box3;
        let (l, w, h) = (b.length, b.width, b.height);
        let (s, c) = b.heading.sin_cos();
        let centre = b.center.coords;
        let at = |x: f64, y: f64, z: f64| centre + DVec3::new(c * x - s * y, s * x + c * y, z);
        let (seed, inst, yaw) = (self.seed, self.instance, b.heading);
        let bottom = -h / 2.0;
        let mut parts = Vec::new();
        match self.kind {
            ObjectKind::Car | ObjectKind::Van => {
                let rw = 0.2 * h.min(1.7);
                let body_h = if self.kind == ObjectKind::Van { 0.58 * h } else { 0.46 * h };
                let body_z0 = bottom + 0.55 * rw;
                let cabin_l = if self.kind == ObjectKind::Van { 0.78 * l } else { 0.52 * l };
                let cabin_x = if self.kind == ObjectKind::Van { -0.08 * l } else { -0.06 * l };
                let roof_t = 0.06;
                let cabin_h = h / 2.0 - (body_z0 + body_h) - roof_t;
                parts.push(cuboid(
                    at(0.0, 0.0, body_z0 + body_h / 2.0),
                    DVec3::new(l / 2.0, w / 2.0, body_h / 2.0),
                    yaw,
                    Material::VehicleBody,
                    seed,
                    inst,
                ));
                parts.push(cuboid(
                    at(cabin_x, 0.0, body_z0 + body_h + cabin_h / 2.0),
                    DVec3::new(cabin_l / 2.0, 0.46 * w, cabin_h / 2.0),
                    yaw,
                    Material::VehicleGlass,
                    seed,
                    inst,
                ));
                parts.push(cuboid(
                    at(cabin_x, 0.0, h / 2.0 - roof_t / 2.0),
                    DVec3::new(cabin_l / 2.0, 0.46 * w, roof_t / 2.0),
                    yaw,
                    Material::VehicleBody,
                    seed,
                    inst,
                ));
                for (fx, fy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                    parts.push(cuboid(
                        at(fx * 0.32 * l, fy * 0.43 * w, bottom + rw),
                        DVec3::new(rw, 0.06 * w, rw),
                        yaw,
                        Material::Wheel,
                        seed,
                        inst,
                    ));
                }
            }
            ObjectKind::Truck => {
                let rw = 0.16 * h;
                let cab_l = 0.24 * l;
                let z0 = bottom + 0.6 * rw;
                let cab_body = 0.5 * (h / 2.0 - 0.12 * h - z0);
                parts.push(cuboid(
                    at(l / 2.0 - cab_l / 2.0, 0.0, z0 + cab_body / 2.0),
                    DVec3::new(cab_l / 2.0, w / 2.0, cab_body / 2.0),
                    yaw,
                    Material::VehicleBody,
                    seed,
                    inst,
                ));
                let glass_top = h / 2.0 - 0.12 * h;
                let glass_h = glass_top - (z0 + cab_body);
                parts.push(cuboid(
                    at(l / 2.0 - cab_l / 2.0, 0.0, z0 + cab_body + glass_h / 2.0),
                    DVec3::new(cab_l / 2.0, 0.48 * w, glass_h / 2.0),
                    yaw,
                    Material::VehicleGlass,
                    seed,
                    inst,
                ));
                let box_l = l - cab_l - 0.2;
                parts.push(cuboid(
                    at(-l / 2.0 + box_l / 2.0, 0.0, (z0 + h / 2.0) / 2.0),
                    DVec3::new(box_l / 2.0, w / 2.0, (h / 2.0 - z0) / 2.0),
                    yaw,
                    Material::Building,
                    seed ^ 0x55,
                    inst,
                ));
                for fx in [0.36, -0.15, -0.38] {
                    for fy in [1.0, -1.0] {
                        parts.push(cuboid(
                            at(fx * l, fy * 0.43 * w, bottom + rw),
                            DVec3::new(rw, 0.06 * w, rw),
                            yaw,
                            Material::Wheel,
                            seed,
                            inst,
                        ));
                    }
                }
            }
            ObjectKind::Pedestrian => {
                let legs_h = 0.47 * h;
                for fy in [1.0, -1.0] {
                    parts.push(cuboid(
                        at(0.0, fy * 0.2 * w, bottom + legs_h / 2.0),
                        DVec3::new(0.2 * l, 0.14 * w, legs_h / 2.0),
                        yaw,
                        Material::Cloth,
                        seed ^ 1,
                        inst,
                    ));
                }
                let torso_h = 0.33 * h;
                parts.push(cuboid(
                    at(0.0, 0.0, bottom + legs_h + torso_h / 2.0),
                    DVec3::new(0.3 * l, 0.5 * w, torso_h / 2.0),
                    yaw,
                    Material::Cloth,
                    seed,
                    inst,
                ));
                let r = (0.065 * h).min(0.45 * l).min(0.45 * w);
                parts.push(sphere(at(0.0, 0.0, h / 2.0 - r - 0.02), r, Material::Skin, seed, inst));
            }
            ObjectKind::Cyclist => {
                let rw = 0.19 * l;
                for fx in [0.3, -0.3] {
                    parts.push(cuboid(
                        at(fx * l, 0.0, bottom + rw),
                        DVec3::new(rw, 0.05 * w, rw),
                        yaw,
                        Material::Wheel,
                        seed,
                        inst,
                    ));
                }
                parts.push(cuboid(
                    at(0.0, 0.0, bottom + 1.6 * rw),
                    DVec3::new(0.3 * l, 0.06 * w, 0.05 * h),
                    yaw,
                    Material::BikeFrame,
                    seed,
                    inst,
                ));
                parts.push(cuboid(
                    at(-0.04 * l, 0.0, bottom + 0.45 * h),
                    DVec3::new(0.1 * l, 0.3 * w, 0.11 * h),
                    yaw,
                    Material::Cloth,
                    seed ^ 1,
                    inst,
                ));
                parts.push(cuboid(
                    at(-0.02 * l, 0.0, bottom + 0.7 * h),
                    DVec3::new(0.13 * l, 0.45 * w, 0.15 * h),
                    yaw,
                    Material::Cloth,
                    seed,
                    inst,
                ));
                let r = (0.065 * h).min(0.45 * w);
                parts.push(sphere(at(0.02 * l, 0.0, h / 2.0 - r - 0.02), r, Material::Skin, seed, inst));
            }
        }
        parts
    }
}

fn scenery(rng: &mut Rng, x_lo: f64, x_hi: f64) -> Vec<Primitive> {
    let mut out = Vec::new();
    for side in [1.0f64, -1.0] {
        // Building fronts.
        let mut x = x_lo;
        while x < x_hi {
            let len = rng.range(8.0, 25.0);
            let height = rng.range(6.0, 20.0);
            let depth = 10.0;
            out.push(cuboid(
                DVec3::new(x + len / 2.0, side * (12.5 + depth / 2.0), height / 2.0),
                DVec3::new(len / 2.0, depth / 2.0, height / 2.0),
                0.0,
                Material::Building,
                rng.next_u64(),
                0,
            ));
            x += len;
            if rng.chance(0.35) {
                let gap = rng.range(3.0, 9.0);
                let bush_h = rng.range(0.7, 1.4);
                out.push(cuboid(
                    DVec3::new(x + gap / 2.0, side * 13.4, bush_h / 2.0),
                    DVec3::new(gap * 0.35, 0.7, bush_h / 2.0),
                    0.0,
                    Material::Bush,
                    rng.next_u64(),
                    0,
                ));
                x += gap;
            }
        }
        // Poles, with trees between them.
        let mut x = x_lo + rng.range(0.0, 10.0);
        while x < x_hi {
            out.push(cuboid(
                DVec3::new(x, side * 8.8, 3.25),
                DVec3::new(0.12, 0.12, 3.25),
                0.0,
                Material::Pole,
                rng.next_u64(),
                0,
            ));
            let next = x + rng.range(18.0, 30.0);
            let mut tx = x + rng.range(4.0, 8.0);
            while tx < next - 4.0 {
                let r = rng.range(1.3, 1.9);
                let trunk_h = 3.3;
                out.push(cuboid(
                    DVec3::new(tx, side * 8.8, trunk_h / 2.0),
                    DVec3::new(0.15, 0.15, trunk_h / 2.0),
                    0.0,
                    Material::Trunk,
                    rng.next_u64(),
                    0,
                ));
                out.push(sphere(
                    DVec3::new(tx, side * 8.8, trunk_h + 0.7 * r),
                    r,
                    Material::Foliage,
                    rng.next_u64(),
                    0,
                ));
                tx += rng.range(6.0, 10.0);
            }
            x = next;
        }
    }
    out
}

struct Lane {
    y: f64,
    heading: f64,
    speed_x: f64,
    kinds: &'static [(ObjectKind, f64)],
    gap: (f64, f64),
    heading_jitter: f64,
}

const VEHICLES: &[(ObjectKind, f64)] =
    &[(ObjectKind::Car, 0.7), (ObjectKind::Van, 0.2), (ObjectKind::Truck, 0.1)];
const CARS_AND_VANS: &[(ObjectKind, f64)] = &[(ObjectKind::Car, 0.8), (ObjectKind::Van, 0.2)];

fn pick(kinds: &[(ObjectKind, f64)], rng: &mut Rng) -> ObjectKind {
    let mut u = rng.f64();
    for (k, p) in kinds {
        if u < *p {
            return *k;
        }
        u -= p;
    }
    kinds[kinds.len() - 1].0
}

fn movers(seed: u64, ego: &Ego, x_lo: f64, x_hi: f64, duration_s: f64) -> Vec<Mover> {
    let mut rng = Rng::new(seed, 3);
    let oncoming = -rng.range(7.0, 11.0);
    let ped_speed = rng.range(1.0, 1.5);
    let lanes = [
        Lane {
            y: -1.75,
            heading: 0.0,
            speed_x: ego.speed,
            kinds: VEHICLES,
            gap: (8.0, 30.0),
            heading_jitter: 0.0,
        },
        Lane {
            y: 1.75,
            heading: std::f64::consts::PI,
            speed_x: oncoming,
            kinds: VEHICLES,
            gap: (8.0, 35.0),
            heading_jitter: 0.0,
        },
        Lane {
            y: -5.25,
            heading: 0.0,
            speed_x: 0.0,
            kinds: CARS_AND_VANS,
            gap: (1.0, 12.0),
            heading_jitter: 0.03,
        },
        Lane {
            y: 5.25,
            heading: std::f64::consts::PI,
            speed_x: 0.0,
            kinds: CARS_AND_VANS,
            gap: (1.0, 12.0),
            heading_jitter: 0.03,
        },
        Lane {
            y: -7.75,
            heading: 0.0,
            speed_x: 4.5,
            kinds: &[(ObjectKind::Cyclist, 1.0)],
            gap: (10.0, 50.0),
            heading_jitter: 0.0,
        },
        Lane {
            y: 7.75,
            heading: std::f64::consts::PI,
            speed_x: -4.0,
            kinds: &[(ObjectKind::Cyclist, 1.0)],
            gap: (10.0, 50.0),
            heading_jitter: 0.0,
        },
        Lane {
            y: -9.6,
            heading: 0.0,
            speed_x: ped_speed,
            kinds: &[(ObjectKind::Pedestrian, 1.0)],
            gap: (4.0, 30.0),
            heading_jitter: 0.05,
        },
        Lane {
            y: 9.6,
            heading: std::f64::consts::PI,
            speed_x: -ped_speed,
            kinds: &[(ObjectKind::Pedestrian, 1.0)],
            gap: (4.0, 30.0),
            heading_jitter: 0.05,
        },
        Lane {
            y: -10.7,
            heading: std::f64::consts::PI,
            speed_x: -1.1,
            kinds: &[(ObjectKind::Pedestrian, 1.0)],
            gap: (5.0, 35.0),
            heading_jitter: 0.05,
        },
        Lane {
            y: 10.7,
            heading: 0.0,
            speed_x: 1.1,
            kinds: &[(ObjectKind::Pedestrian, 1.0)],
            gap: (5.0, 35.0),
            heading_jitter: 0.05,
        },
        Lane {
            y: -11.7,
            heading: 1.0,
            speed_x: 0.0,
            kinds: &[(ObjectKind::Pedestrian, 1.0)],
            gap: (6.0, 45.0),
            heading_jitter: 3.0,
        },
        Lane {
            y: 11.7,
            heading: -1.0,
            speed_x: 0.0,
            kinds: &[(ObjectKind::Pedestrian, 1.0)],
            gap: (6.0, 45.0),
            heading_jitter: 3.0,
        },
    ];
    let mut out = Vec::new();
    for lane in &lanes {
        // Lay the lane out at t = 0 wide enough to stay populated for the whole drive.
        let drift = lane.speed_x.abs() * duration_s;
        let mut x = x_lo - drift - 10.0;
        let end = x_hi + drift + 10.0;
        while x < end {
            let kind = pick(lane.kinds, &mut rng);
            let size = kind.draw_size(&mut rng);
            let gap = rng.range(lane.gap.0, lane.gap.1);
            let cx = x + gap + size.0 / 2.0;
            x = cx + size.0 / 2.0;
            // Keep the ego's own lane clear around the ego (12 m ahead, 10 m behind).
            if lane.y == ego.y && (cx - ego.x0).abs() < 12.0 + size.0 {
                continue;
            }
            let index = out.len() as u64;
            let Ok(instance) = u16::try_from(index + 1) else { break };
            // Parked cars and pedestrians deviate a little from their lane's heading; people
            // standing still face anywhere.
            let heading = ringaug_geometry::normalize_angle(
                lane.heading + lane.heading_jitter * (2.0 * rng.f64() - 1.0),
            );
            out.push(Mover {
                id: tracking_id(seed, index),
                instance,
                kind,
                seed: rng.next_u64(),
                size,
                x0: cx,
                y: lane.y,
                heading,
                speed_x: lane.speed_x,
            });
        }
    }
    out
}
