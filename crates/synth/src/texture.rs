//! Procedural appearance: every surface carries patterns and noise (never a flat colour), so a
//! pixel that lands in the wrong place shows.

use crate::rng::{hash3, value_noise};
use glam::{DVec3, Vec3};

/// What a surface is made of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Material {
    /// A building facade with a window grid.
    Building,
    /// A metal pole.
    Pole,
    /// Tree bark.
    Trunk,
    /// Tree crown (porous: LiDAR sees through it partly).
    Foliage,
    /// A bush.
    Bush,
    /// Painted vehicle body with lights and a trim line.
    VehicleBody,
    /// Vehicle windows.
    VehicleGlass,
    /// A tyre.
    Wheel,
    /// Clothes.
    Cloth,
    /// Skin.
    Skin,
    /// A bicycle frame.
    BikeFrame,
}

impl Material {
    /// LiDAR return strength of the material.
    pub fn intensity(self) -> f32 {
        match self {
            Self::Building => 0.18,
            Self::Pole => 0.35,
            Self::Trunk | Self::Foliage | Self::Bush => 0.12,
            Self::VehicleBody => 0.25,
            Self::VehicleGlass => 0.05,
            Self::Wheel => 0.04,
            Self::Cloth | Self::Skin => 0.1,
            Self::BikeFrame => 0.3,
        }
    }

    /// Whether a LiDAR beam partly passes through (a second return behind it).
    pub fn porous(self) -> bool {
        matches!(self, Self::Foliage | Self::Bush)
    }
}

fn palette(seed: u64, options: &[[f32; 3]]) -> Vec3 {
    let i = (hash3(seed as i64, 17, 3) * options.len() as f64) as usize;
    Vec3::from(options[i.min(options.len() - 1)])
}

const CAR_COLOURS: [[f32; 3]; 9] = [
    [0.78, 0.78, 0.80],
    [0.08, 0.08, 0.09],
    [0.62, 0.06, 0.07],
    [0.10, 0.22, 0.55],
    [0.85, 0.85, 0.82],
    [0.35, 0.36, 0.38],
    [0.15, 0.40, 0.22],
    [0.85, 0.65, 0.10],
    [0.45, 0.30, 0.20],
];
const CLOTH_COLOURS: [[f32; 3]; 8] = [
    [0.10, 0.12, 0.30],
    [0.55, 0.10, 0.12],
    [0.12, 0.12, 0.12],
    [0.80, 0.78, 0.70],
    [0.20, 0.45, 0.25],
    [0.70, 0.45, 0.10],
    [0.35, 0.25, 0.50],
    [0.15, 0.45, 0.65],
];
const FACADE_COLOURS: [[f32; 3]; 6] = [
    [0.62, 0.55, 0.48],
    [0.55, 0.35, 0.28],
    [0.70, 0.70, 0.66],
    [0.45, 0.47, 0.50],
    [0.75, 0.66, 0.50],
    [0.40, 0.30, 0.26],
];

fn grain(p: DVec3, scale: f64, seed: u64) -> f32 {
    (value_noise(p.x * scale + p.z * 0.37 * scale, p.y * scale + p.z * scale, seed) as f32) - 0.5
}

/// Albedo of a primitive's surface at local point `q` with local normal `n`; `half` is the
/// cuboid's half extent (zero for spheres).
pub fn albedo(material: Material, seed: u64, q: DVec3, n: DVec3, half: DVec3) -> Vec3 {
    match material {
        Material::Building => {
            let base = palette(seed, &FACADE_COLOURS) * (1.0 + 0.15 * grain(q, 2.0, seed));
            if n.z.abs() > 0.5 {
                return Vec3::splat(0.35) * (1.0 + 0.2 * grain(q, 1.0, seed));
            }
            // Horizontal coordinate along the face, vertical from the ground.
            let along = if n.x.abs() > 0.5 { q.y } else { q.x };
            let up = q.z + half.z;
            let (wu, wv) = ((along + 100.0).rem_euclid(3.0), up.rem_euclid(3.2));
            let window = up > 1.2 && (0.8..2.2).contains(&wu) && (0.9..2.5).contains(&wv);
            let frame = up > 1.2 && (0.7..2.3).contains(&wu) && (0.8..2.6).contains(&wv);
            if window {
                let floor = (up / 3.2).floor() as i64;
                let col = ((along + 100.0) / 3.0).floor() as i64;
                let lit = hash3(col, floor, seed) as f32;
                Vec3::new(0.12, 0.16, 0.22) + Vec3::splat(0.25 * lit * lit) + 0.05 * grain(q, 6.0, seed)
            } else if frame {
                Vec3::splat(0.85)
            } else {
                base
            }
        }
        Material::Pole => Vec3::new(0.42, 0.43, 0.45) * (1.0 + 0.25 * grain(q, 8.0, seed)),
        Material::Trunk => {
            let bark = (value_noise(q.x * 12.0 + q.y * 12.0, q.z * 2.0, seed) as f32) - 0.5;
            Vec3::new(0.33, 0.22, 0.13) * (1.0 + 0.5 * bark)
        }
        Material::Foliage | Material::Bush => {
            let leaf = (value_noise(q.x * 3.0 + q.z * 2.0, q.y * 3.0 - q.z, seed) as f32) - 0.5;
            let fine = grain(q, 11.0, seed ^ 7);
            let base = if material == Material::Bush {
                Vec3::new(0.14, 0.32, 0.10)
            } else {
                Vec3::new(0.18, 0.42, 0.12)
            };
            base * (1.0 + 0.7 * leaf + 0.3 * fine)
        }
        Material::VehicleBody => {
            let paint = palette(seed, &CAR_COLOURS);
            let up = q.z + half.z;
            // Lights on the front (+x) and back (−x) faces.
            if n.x.abs() > 0.5 && up > half.z * 1.1 && up < half.z * 1.6 && q.y.abs() > half.y * 0.55 {
                return if n.x > 0.0 { Vec3::new(0.95, 0.93, 0.75) } else { Vec3::new(0.75, 0.05, 0.05) };
            }
            // A licence plate in the middle of front and back.
            if n.x.abs() > 0.5 && q.y.abs() < 0.26 && up > half.z * 0.5 && up < half.z * 0.85 {
                return Vec3::new(0.92, 0.92, 0.88);
            }
            // Trim line along the sides, dark sills, and fine speckle.
            let trim = if (up - half.z * 1.2).abs() < 0.035 { 0.55 } else { 1.0 };
            let sill = if up < half.z * 0.35 { 0.45 } else { 1.0 };
            paint * trim * sill * (1.0 + 0.18 * grain(q, 7.0, seed))
        }
        Material::VehicleGlass => {
            let streak = ((q.x * 1.7 + q.z * 3.0).sin() * 0.5 + 0.5) as f32;
            Vec3::new(0.08, 0.10, 0.13) + Vec3::splat(0.12 * streak) + 0.03 * grain(q, 9.0, seed)
        }
        Material::Wheel => {
            let r = (q.x * q.x + q.z * q.z).sqrt();
            if n.y.abs() > 0.5 && r < half.x * 0.55 {
                Vec3::splat(0.55) * (1.0 + 0.2 * grain(q, 20.0, seed))
            } else {
                Vec3::splat(0.05) * (1.0 + 0.4 * grain(q, 15.0, seed))
            }
        }
        Material::Cloth => {
            let colour = palette(seed, &CLOTH_COLOURS);
            let stripe = if ((q.z * 9.0).floor() as i64).rem_euclid(2) == 0 { 1.0 } else { 0.78 };
            colour * stripe * (1.0 + 0.2 * grain(q, 10.0, seed))
        }
        Material::Skin => Vec3::new(0.80, 0.60, 0.48) * (1.0 + 0.1 * grain(q, 10.0, seed)),
        Material::BikeFrame => {
            let colour = palette(seed ^ 99, &CLOTH_COLOURS);
            let band =
                if ((q.x * 5.0).floor() as i64).rem_euclid(2) == 0 { colour } else { Vec3::splat(0.1) };
            band * (1.0 + 0.2 * grain(q, 12.0, seed))
        }
    }
}

/// Albedo of the ground at world (x, y): road with lane markings, bike lanes, sidewalks with
/// tiles, and verges.
pub fn ground_albedo(x: f64, y: f64, seed: u64) -> Vec3 {
    let ay = y.abs();
    let coarse = value_noise(x * 0.4, y * 0.4, seed) as f32 - 0.5;
    let fine = value_noise(x * 6.0, y * 6.0, seed ^ 1) as f32 - 0.5;
    let asphalt = Vec3::splat(0.30) * (1.0 + 0.25 * coarse + 0.25 * fine);
    if ay < 7.0 {
        // Double yellow centre line, dashed white lane lines, solid white edge lines.
        if (ay - 0.15).abs() < 0.06 {
            return Vec3::new(0.85, 0.70, 0.15);
        }
        if (ay - 3.5).abs() < 0.075 && (x.rem_euclid(9.0)) < 3.0 {
            return Vec3::splat(0.9) * (1.0 + 0.05 * fine);
        }
        if (ay - 6.85).abs() < 0.08 {
            return Vec3::splat(0.88);
        }
        asphalt
    } else if ay < 8.5 {
        // Bike lane: tinted asphalt with a bicycle-lane stencil every 25 m.
        let stencil = (x.rem_euclid(25.0) - 12.0).abs() < 0.6 && (ay - 7.75).abs() < 0.3;
        if stencil { Vec3::splat(0.85) } else { asphalt * Vec3::new(1.05, 0.85, 0.8) }
    } else if ay < 12.5 {
        let joint = x.rem_euclid(1.5) < 0.04 || (ay - 8.5).rem_euclid(1.5) < 0.04;
        let concrete = Vec3::new(0.62, 0.60, 0.57) * (1.0 + 0.12 * coarse + 0.15 * fine);
        if joint { concrete * 0.6 } else { concrete }
    } else {
        Vec3::new(0.35, 0.33, 0.22) * (1.0 + 0.3 * coarse + 0.3 * fine)
    }
}

/// Sky colour for a unit direction in the world frame.
pub fn sky(dir: DVec3) -> Vec3 {
    let up = dir.z.clamp(-1.0, 1.0) as f32;
    Vec3::new(0.62, 0.74, 0.90) * (1.0 - 0.35 * up.max(0.0)) + Vec3::new(0.05, 0.05, 0.08) * up.max(0.0)
}
