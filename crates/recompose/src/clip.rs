//! Clips: L consecutive frames of one segment recomposed together, for temporal detectors.
//!
//! [`Recomposer::clip`] reads as its stages: the clip's frames, their scenes and poses and one
//! raw/empty choice; the object count and τ_o of the clip; placement once, in the vehicle frame of
//! the clip's middle frame (its reference: the view rule holds there, and the view of an object
//! turns least over the clip from there), of static objects and of moving ones along straight
//! paths on the ground, each checked in every frame against that frame's freespace, labels and the
//! other insertions; the insertion near → far into every frame with one occlusion decision per
//! clip; one rig motion for every frame; the labels per frame, with track ids and velocities.
//!
//! An object's path is fixed in the clip's world (Waymo's global frame): frame k renders it at
//! its place at frame k's timestamp, from frame k's pose, with the same model.

use crate::error::RecomposeError;
use crate::key::{ClipKey, Stream};
use crate::place::{collides, draw_position, on_freespace, placed_box};
use crate::raster::{LOD_MAX_FOOTPRINT_PX, ObjectImage};
use crate::rig::RigMotion;
use crate::sample::{
    Canvas, Occlusion, PREVIEW_FOOTPRINT_PX, PREVIEW_MARGIN, PREVIEW_SCALE, Recomposer, Sample, Stats,
    apply_motion, finish_labels, mask_areas, preview_camera, range_of, reject,
};
use crate::store::{Scene, movable_labels};
use crate::{RewarpStats, SampleKey};
use rand::RngExt;
use rand::seq::IndexedRandom;
use ringaug_core::{CameraRgbd, ObjectClass};
use ringaug_geometry::{Box3, DVec3, Global, PinholeCamera, Point3, Rigid3, Vehicle};
use std::collections::BTreeMap;

/// An inserted object of a clip: where it is at any time of the clip.
#[derive(Clone, Debug, PartialEq)]
pub struct ClipTrack {
    /// Its track id in every frame's labels.
    pub track: String,
    /// The database object.
    pub db_object: usize,
    /// Class.
    pub class: ObjectClass,
    /// Its box at the clip's reference frame (the middle one), in the global frame.
    pub box_global: Box3<Global>,
    /// Its velocity in the global frame (m/s; zero for a static object).
    pub velocity_global: [f64; 3],
    /// The reference frame's timestamp (µs).
    pub t_ref_micros: i64,
}

impl ClipTrack {
    /// Its box at time `t_micros`, in the global frame (a straight path at constant velocity).
    pub fn box_at(&self, t_micros: i64) -> Box3<Global> {
        let dt = (t_micros - self.t_ref_micros) as f64 * 1e-6;
        let [x, y, z] = self.velocity_global;
        let c = self.box_global.center.coords + DVec3::new(x, y, z) * dt;
        Box3 { center: Point3::from_coords(c), ..self.box_global }
    }

    /// Whether it moves.
    pub fn moving(&self) -> bool {
        self.velocity_global.iter().any(|v| *v != 0.0)
    }
}

/// One frame of a clip.
#[derive(Clone, Debug, PartialEq)]
pub struct ClipFrame {
    /// The frame's database index.
    pub index: usize,
    /// `Frame.timestamp_micros`.
    pub timestamp_micros: i64,
    /// The frame's pose (Waymo's `Frame.pose`); the labels are in the moved rig's frame,
    /// `global_from_vehicle · vehicle_from_moved` from the global frame ([`Clip::motion`]).
    pub global_from_vehicle: Rigid3<Global, Vehicle>,
    /// The recomposed frame: its `key` is (seed, epoch, the frame's database index) of the
    /// clip's seed and epoch, its `stats` the clip's (placement and rig figures over every
    /// frame; only `rewarp` is this frame's), its objects carry their `track` and `velocity`
    /// and are every track of the clip (a label that no camera of this frame shows has no
    /// `per_camera` entry; `ringaug epochs` writes only those some view shows).
    pub sample: Sample,
}

/// A recomposed clip.
#[derive(Clone, Debug, PartialEq)]
pub struct Clip {
    /// Its key.
    pub key: ClipKey,
    /// The segment.
    pub segment: String,
    /// Whether every frame is the empty scene (one choice per clip).
    pub empty: bool,
    /// The rig motion of every frame (a rig is a mounting: one per clip).
    pub motion: RigMotion,
    /// The frames, in time order.
    pub frames: Vec<ClipFrame>,
    /// The inserted objects, in insertion order (near → far in the reference frame).
    pub tracks: Vec<ClipTrack>,
    /// Placement over the whole clip (tried, placed, rejected by reason; rig draws).
    pub stats: Stats,
}

/// A planned insertion of a clip: its object, its box in each frame's vehicle frame, its path
/// (box and velocity in the reference frame's vehicle frame).
struct ClipPlan {
    object: usize,
    boxes: Vec<Box3>,
    velocity_ref: DVec3,
    box_ref: Box3,
}

/// The frames of a clip loaded: scenes, poses, timestamps, its reference frame, and each frame
/// from the reference's vehicle frame.
struct ClipScenes {
    indices: Vec<usize>,
    scenes: Vec<Scene>,
    poses: Vec<Rigid3<Global, Vehicle>>,
    times_micros: Vec<i64>,
    /// The middle frame, `(L − 1) / 2`.
    reference: usize,
    /// `vehicle_k_from_vehicle_ref` per frame.
    from_reference: Vec<Rigid3<Vehicle, Vehicle>>,
}

impl ClipScenes {
    /// Seconds from the reference frame to frame `k`.
    fn dt(&self, k: usize) -> f64 {
        (self.times_micros[k] - self.times_micros[self.reference]) as f64 * 1e-6
    }
}

impl Recomposer {
    /// Whether clip `key` uses the empty scenes: within each block of `mix_block` consecutive
    /// clips exactly `round(r_empty · mix_block)` do, in a shuffled order.
    pub fn is_empty_clip(&self, key: &ClipKey) -> bool {
        self.empty_in_block(key.block_rng(Stream::Mix, self.config().mix_block as u64), key.clip)
    }

    /// The clip of `key`: its frames recomposed together (module docs).
    pub fn clip(&self, key: ClipKey) -> Result<Clip, RecomposeError> {
        let clips = self.clip_frames();
        let frames = usize::try_from(key.clip)
            .ok()
            .and_then(|c| clips.get(c))
            .ok_or_else(|| self.clip_out_of_range(key.clip, clips.len()))?;
        let empty = self.is_empty_clip(&key) || !self.raw_allowed(frames[0]);
        let clip = self.load_clip(frames, empty)?;
        let cfg = self.config();
        let mut stats = Stats {
            occlusion_threshold: *cfg
                .occlusion_thresholds
                .choose(&mut key.rng(Stream::Occlusion))
                .unwrap_or(&0.5),
            ..Stats::default()
        };
        let total = key.rng(Stream::Count).random_range(cfg.min_objects..=cfg.max_objects);
        let areas: Vec<Vec<Vec<usize>>> = clip.scenes.iter().map(mask_areas).collect();
        let at = clip.reference;
        stats.wanted = total.saturating_sub(self.counted_originals(&clip.scenes[at], &areas[at]));
        let plans = self.plan_clip(&key, &clip, &mut stats);
        let velocities: Vec<BTreeMap<String, [f64; 2]>> =
            clip.indices.iter().map(|&i| self.original_velocities(i)).collect::<Result<_, _>>()?;
        let ClipScenes { indices, scenes, poses, times_micros, reference, .. } = clip;
        // What each frame's sample keeps of its scene, which the canvas consumes.
        let meta: Vec<(String, usize, Option<ringaug_freespace::FreespaceMap>)> =
            scenes.iter().map(|s| (s.segment.clone(), s.frame, s.freespace.clone())).collect();
        let grounds: Vec<ringaug_freespace::GroundPlane> = scenes.iter().map(|s| s.ground).collect();
        let mut canvases: Vec<Canvas> = scenes
            .into_iter()
            .zip(areas)
            .zip(&velocities)
            .map(|((scene, area), v)| {
                let tracks: Vec<String> = scene.movable.iter().map(|(_, _, id)| id.clone()).collect();
                let mut canvas = Canvas::new(scene, area);
                for (o, id) in canvas.objects.iter_mut().zip(tracks) {
                    o.velocity = v.get(&id).copied();
                    o.track = Some(id);
                }
                canvas
            })
            .collect();
        let tracks = self.insert_clip(
            &key,
            &mut canvases,
            plans,
            &poses,
            (reference, times_micros[reference]),
            &mut stats,
        )?;
        let mut rewarps = vec![Vec::new(); canvases.len()];
        let motion = self.move_clip_rig(&key, &indices, &grounds, &mut canvases, &mut rewarps, &mut stats)?;
        let frames = canvases
            .into_iter()
            .zip(rewarps)
            .zip(meta)
            .enumerate()
            .map(|(k, ((canvas, rewarp), (segment, frame, freespace)))| {
                let Canvas { cameras, mut objects, area, .. } = canvas;
                finish_labels(&cameras, &mut objects, &area);
                let rewarp =
                    if rewarp.is_empty() { vec![RewarpStats::default(); cameras.len()] } else { rewarp };
                ClipFrame {
                    index: indices[k],
                    timestamp_micros: times_micros[k],
                    global_from_vehicle: poses[k],
                    sample: Sample {
                        key: SampleKey::new(key.seed, key.epoch, indices[k] as u64),
                        segment,
                        frame,
                        empty,
                        motion,
                        cameras,
                        rewarp,
                        objects,
                        stats: stats.clone(),
                        freespace,
                    },
                }
            })
            .collect::<Vec<_>>();
        let segment = frames.first().map(|f| f.sample.segment.clone()).unwrap_or_default();
        Ok(Clip { key, segment, empty, motion, frames, tracks, stats })
    }

    fn clip_out_of_range(&self, clip: u64, clips: usize) -> RecomposeError {
        let c = &self.config().clip;
        RecomposeError::ClipOutOfRange {
            path: self.database().root().to_path_buf(),
            clip,
            clips,
            len: c.len,
            stride: c.stride,
        }
    }

    /// The scenes, poses and timestamps of a clip's frames.
    fn load_clip(&self, frames: &[usize], empty: bool) -> Result<ClipScenes, RecomposeError> {
        let db = self.database();
        let only = self.config().camera_subset();
        let scenes =
            frames.iter().map(|&i| db.load_scene_of(i, empty, only)).collect::<Result<Vec<_>, _>>()?;
        let poses = frames.iter().map(|&i| db.pose(i)).collect::<Result<Vec<_>, _>>()?;
        let times_micros =
            frames.iter().map(|&i| db.frame_record(i).map_or(0, |(_, f)| f.timestamp_micros)).collect();
        let reference = (frames.len() - 1) / 2;
        let from_reference = poses.iter().map(|p| p.inverse().then_from(&poses[reference])).collect();
        Ok(ClipScenes { indices: frames.to_vec(), scenes, poses, times_micros, reference, from_reference })
    }

    /// The velocity over the ground of each labelled object of database frame `index`, in its
    /// vehicle frame, from the label with the same id in the frames just before and after it in
    /// the segment (a central difference, one-sided at a segment's ends); an object labelled in
    /// no neighbouring frame has none.
    fn original_velocities(&self, index: usize) -> Result<BTreeMap<String, [f64; 2]>, RecomposeError> {
        let db = self.database();
        let frames = db.frames();
        let (seg, at) = frames[index];
        // A sparsely annotated segment labels a track in one frame: its neighbours' labels are
        // not in the annotated set, so its originals have no velocity.
        if db.segments()[seg].sparse_labels.is_some() {
            return Ok(BTreeMap::new());
        }
        let neighbour = |j: Option<usize>, f: Option<usize>| -> Option<usize> {
            let (j, f) = (j?, f?);
            (frames.get(j) == Some(&(seg, f))).then_some(j)
        };
        let before = neighbour(index.checked_sub(1), at.checked_sub(1));
        let after = neighbour(Some(index + 1), Some(at + 1));
        let here_from_global = db.pose(index)?.inverse();
        let centres = |j: usize| -> Result<(i64, BTreeMap<String, DVec3>), RecomposeError> {
            let global_from = db.pose(j)?;
            let rec = db.frame_record(j).map(|(_, r)| r);
            let t = rec.map_or(0, |r| r.timestamp_micros);
            let labels = rec.map(|r| movable_labels(&r.labels)).unwrap_or_default();
            Ok((t, labels.into_iter().map(|(_, b, id)| (id, (global_from * b.center).coords)).collect()))
        };
        let here = centres(index)?;
        let (a, b) = (before.map(centres).transpose()?, after.map(centres).transpose()?);
        let mut out = BTreeMap::new();
        for (id, c) in &here.1 {
            let pa = a.as_ref().and_then(|(t, m)| m.get(id).map(|p| (*t, *p)));
            let pb = b.as_ref().and_then(|(t, m)| m.get(id).map(|p| (*t, *p)));
            let (from, to) = match (pa, pb) {
                (Some(x), Some(y)) => (x, y),
                (Some(x), None) => (x, (here.0, *c)),
                (None, Some(y)) => ((here.0, *c), y),
                (None, None) => continue,
            };
            let dt = (to.0 - from.0) as f64 * 1e-6;
            if dt <= 0.0 {
                continue;
            }
            let v = here_from_global.rotation() * ((to.1 - from.1) / dt);
            out.insert(id.clone(), [v.x, v.y]);
        }
        Ok(out)
    }

    /// Placement for a clip: positions from the reference frame's freespace, the object and its
    /// box by the view rule there, whether it moves and how fast; then its box in every frame,
    /// each on that frame's freespace, clear of that frame's labels and of every other insertion.
    fn plan_clip(&self, key: &ClipKey, clip: &ClipScenes, stats: &mut Stats) -> Vec<ClipPlan> {
        let cfg = self.config();
        let scene = &clip.scenes[clip.reference];
        let mut plans: Vec<ClipPlan> = Vec::new();
        let Some((map, cells)) = self.placement_cells(scene, stats) else { return plans };
        let attempts = (stats.wanted as f64 * cfg.attempt_factor).ceil() as usize;
        let (mut pos_rng, mut obj_rng, mut motion_rng) =
            (key.rng(Stream::Position), key.rng(Stream::Object), key.rng(Stream::Motion));
        let objects = self.database().objects();
        while stats.tried < attempts && plans.len() < stats.wanted {
            stats.tried += 1;
            let target = draw_position(map, &cells, &mut pos_rng);
            // Always two draws per attempt: the gate and the speed.
            let (moves, u) =
                (motion_rng.random_bool(cfg.clip.moving_share), motion_rng.random_range(0.0..1.0));
            let Some(object) = self.candidates().choose(objects, target, cfg, &mut obj_rng) else {
                reject(stats, "no_object");
                continue;
            };
            let box_ref = placed_box(&objects[object], target, &scene.ground, cfg.view_rule);
            let [lo, hi] = cfg.clip.speed_of(objects[object].class);
            let speed = if moves { lo + (hi - lo) * u } else { 0.0 };
            let velocity_ref = path_velocity(&box_ref, &scene.ground, speed);
            let boxes: Vec<Box3> = (0..clip.scenes.len())
                .map(|k| {
                    let c = box_ref.center.coords + velocity_ref * clip.dt(k);
                    Box3 { center: Point3::from_coords(c), ..box_ref }.transformed(&clip.from_reference[k])
                })
                .collect();
            if let Err(reason) = self.clip_box_fits(&boxes, clip, &plans) {
                reject(stats, reason);
                continue;
            }
            plans.push(ClipPlan { object, boxes, velocity_ref, box_ref });
        }
        plans
    }

    /// Whether an insertion's boxes (one per frame) stand on each frame's freespace, clear of its
    /// labels (which move) and of the other insertions in the same frame.
    fn clip_box_fits(
        &self,
        boxes: &[Box3],
        clip: &ClipScenes,
        plans: &[ClipPlan],
    ) -> Result<(), &'static str> {
        let cfg = self.config();
        let m = cfg.collision_margin_m;
        for (k, (b, scene)) in boxes.iter().zip(&clip.scenes).enumerate() {
            let Some(map) = &scene.freespace else { return Err("no_freespace_map") };
            if !on_freespace(map, b, cfg.footprint) {
                return Err("off_freespace");
            }
            if scene.movable.iter().any(|(_, o, _)| collides(b, o, m))
                || scene.unlabelled.iter().any(|o| collides(b, o, m))
                || plans.iter().any(|p| collides(b, &p.boxes[k], m))
            {
                return Err("collision");
            }
        }
        Ok(())
    }

    /// Insertion for a clip: near → far in the reference frame, each object rendered into every
    /// frame and judged once for the clip ([`Recomposer::judge`] over the frames' figures), then
    /// drawn into every frame. The tracks of those inserted.
    fn insert_clip(
        &self,
        key: &ClipKey,
        canvases: &mut [Canvas],
        mut plans: Vec<ClipPlan>,
        poses: &[Rigid3<Global, Vehicle>],
        (reference, t_ref_micros): (usize, i64),
        stats: &mut Stats,
    ) -> Result<Vec<ClipTrack>, RecomposeError> {
        plans.sort_by(|a, b| range_of(&a.box_ref).total_cmp(&range_of(&b.box_ref)));
        let tau = stats.occlusion_threshold;
        let cams: Vec<Vec<PinholeCamera>> =
            canvases.iter().map(|c| c.cameras.iter().map(|v| v.cam).collect()).collect();
        let previews: Vec<Vec<PinholeCamera>> =
            cams.iter().map(|cs| cs.iter().map(preview_camera).collect()).collect();
        let mut tracks = Vec::new();
        for plan in plans {
            let model = self.database().model(plan.object)?;
            let judge =
                |canvases: &[Canvas], cams: &[Vec<PinholeCamera>], scale: usize, fp: f32, tau: f64| {
                    let mut renders: Vec<Vec<Option<ObjectImage>>> = cams
                        .iter()
                        .zip(&plan.boxes)
                        .map(|(cs, b)| self.render_object(&model, b, cs, fp))
                        .collect();
                    let tests: Vec<Occlusion> =
                        canvases.iter().zip(&mut renders).map(|(c, r)| self.occlusion(c, r, scale)).collect();
                    let pairs: Vec<(&Canvas, &Occlusion)> = canvases.iter().zip(&tests).collect();
                    let verdict = self.judge(&pairs, tau);
                    (verdict, renders, tests)
                };
            if tau + PREVIEW_MARGIN < 1.0 {
                let (verdict, _, _) =
                    judge(canvases, &previews, PREVIEW_SCALE, PREVIEW_FOOTPRINT_PX, tau + PREVIEW_MARGIN);
                if let Err(reason) = verdict
                    && reason != "not_visible"
                {
                    reject(stats, reason);
                    continue;
                }
            }
            let (verdict, renders, tests) = judge(canvases, &cams, 1, LOD_MAX_FOOTPRINT_PX, tau);
            if let Err(reason) = verdict {
                reject(stats, reason);
                continue;
            }
            let track = format!("ringaug-{}-{}", key.clip, tracks.len());
            let velocity_global = poses[reference].rotation() * plan.velocity_ref;
            for (k, ((canvas, r), test)) in canvases.iter_mut().zip(&renders).zip(tests).enumerate() {
                let mut o = self.inserted_object(plan.object, plan.boxes[k]);
                let v = poses[k].inverse().rotation() * velocity_global;
                o.track = Some(track.clone());
                o.velocity = Some([v.x, v.y]);
                canvas.accept(o, r, test);
            }
            stats.placed += 1;
            tracks.push(ClipTrack {
                track,
                db_object: plan.object,
                class: self.database().objects()[plan.object].class,
                box_global: plan.box_ref.transformed(&poses[reference]),
                velocity_global: velocity_global.to_array(),
                t_ref_micros,
            });
        }
        Ok(tracks)
    }

    /// One rig motion for the whole clip: motions are drawn from the clip's key until one leaves
    /// at most `max_unobserved` of every camera of every frame unobserved; then every frame takes
    /// its re-render. When none does, every frame keeps the nominal rig.
    fn move_clip_rig(
        &self,
        key: &ClipKey,
        indices: &[usize],
        grounds: &[ringaug_freespace::GroundPlane],
        canvases: &mut [Canvas],
        rewarps: &mut [Vec<RewarpStats>],
        stats: &mut Stats,
    ) -> Result<RigMotion, RecomposeError> {
        let cfg = &self.config().rig;
        let mut statics: Option<Vec<Vec<(f64, CameraRgbd)>>> = None;
        for motion in RigMotion::clip_draws(key, cfg).take(cfg.max_draws) {
            stats.rig_draws += 1;
            if motion.is_identity() {
                return Ok(motion);
            }
            let statics = match &mut statics {
                Some(s) => s,
                None => statics
                    .insert(indices.iter().map(|&i| self.neighbour_statics(i)).collect::<Result<_, _>>()?),
            };
            let mut warped = Vec::with_capacity(canvases.len());
            let mut worst = 0.0f64;
            for ((canvas, s), ground) in canvases.iter().zip(statics.iter_mut()).zip(grounds) {
                let Some(w) = self.rewarp_frame(&motion, s, ground, &canvas.cameras, &canvas.objects)? else {
                    worst = f64::INFINITY;
                    break;
                };
                worst = self.worst_unobserved(&w, &canvas.cameras, worst);
                if worst > cfg.max_unobserved {
                    break;
                }
                warped.push(w);
            }
            if worst <= cfg.max_unobserved {
                stats.rig_unobserved = worst;
                for ((canvas, w), r) in canvases.iter_mut().zip(warped).zip(rewarps.iter_mut()) {
                    *r = vec![RewarpStats::default(); canvas.cameras.len()];
                    apply_motion(&motion, w, &mut canvas.cameras, r, &mut canvas.objects);
                }
                return Ok(motion);
            }
        }
        stats.rig_nominal = true;
        Ok(RigMotion::default())
    }
}

/// The velocity (vehicle frame, m/s) of an object driving along its heading at `speed_mps` over
/// `ground`: horizontal along the heading, climbing with the ground's slope.
fn path_velocity(b: &Box3, ground: &ringaug_freespace::GroundPlane, speed_mps: f64) -> DVec3 {
    if speed_mps == 0.0 {
        return DVec3::ZERO;
    }
    let (c, s) = (b.heading.cos(), b.heading.sin());
    let (x, y) = (b.center.x(), b.center.y());
    let slope = ground.ground_z(x + c, y + s) - ground.ground_z(x, y);
    DVec3::new(c, s, slope) * speed_mps
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_track_moves_on_its_line() {
        let t = ClipTrack {
            track: "x".into(),
            db_object: 0,
            class: ObjectClass::Vehicle,
            box_global: Box3 {
                center: Point3::new(1.0, 2.0, 3.0),
                length: 4.0,
                width: 2.0,
                height: 1.5,
                heading: 0.3,
            },
            velocity_global: [1.0, -2.0, 0.0],
            t_ref_micros: 1_000_000,
        };
        let b = t.box_at(1_500_000);
        assert!((b.center.x() - 1.5).abs() < 1e-12 && (b.center.y() - 1.0).abs() < 1e-12);
        assert!(t.moving());
    }
}
