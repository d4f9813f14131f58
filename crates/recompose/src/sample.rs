//! One ring sample: a scene from the database, objects inserted into all five cameras.
//!
//! [`Recomposer::sample`] reads as its stages: choose the scene and its raw/empty mix, draw the
//! counts and τ_o, plan the placements (freespace, view rule, ground, footprint, collision),
//! then render near → far into every camera with the occlusion filter, and write the labels.

use crate::config::{RawScenes, RecomposeConfig};
use crate::error::RecomposeError;
use crate::key::{SampleKey, Stream};
use crate::place::{Candidates, collides, draw_position, on_freespace, placed_box, sampling_cells};
use crate::raster::{
    LOD_MAX_FOOTPRINT_PX, ObjectImage, ObjectLevels, RasterParams, hull_pixel_rect, overlaps_image,
    render_object_lod,
};
use crate::rewarp::{Neighbours, RewarpParams, RewarpStats, Rewarped, RgbdView, rewarp_ring_within};
use crate::rig::RigMotion;
use crate::store::{Database, Scene};
use rand::RngExt;
use rand::seq::{IndexedRandom, SliceRandom};
use ringaug_core::{CameraName, CameraRgbd, ObjectClass, Rig};
use ringaug_freespace::GroundPlane;
use ringaug_geometry::{Box3, CameraModel, MmdetBox, PinholeCamera};
use serde::Serialize;
use std::collections::BTreeMap;
use std::ops::Range;

/// Where an inserted object came from.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Source {
    /// Segment id.
    pub segment: String,
    /// Frame index in the segment.
    pub frame: usize,
    /// Tracking id.
    pub track_id: String,
}

/// An object as seen by one camera in the final images.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CameraView {
    /// 2D box of its visible pixels [x0, y0, x1, y1] (px, exclusive right/bottom edges).
    pub bbox2d: [u32; 4],
    /// Visible pixels.
    pub pixels: usize,
    /// Visible pixels ÷ the pixels it would cover unoccluded in this camera (inserted objects),
    /// or ÷ its mask pixels in the stored scene (original objects).
    pub visible: f64,
}

/// One labelled object of a sample.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleObject {
    /// Class.
    pub class: ObjectClass,
    /// Box in the (unperturbed) vehicle frame.
    pub box3: Box3,
    /// Inserted by recomposition, or an original label of the scene.
    pub inserted: bool,
    /// Provenance of an inserted object.
    pub source: Option<Source>,
    /// Index of the database object (inserted objects).
    pub db_object: Option<usize>,
    /// Visible fraction over all cameras together.
    pub visible: f64,
    /// Per camera where any pixel is visible, in Waymo's camera order.
    pub per_camera: Vec<(CameraName, CameraView)>,
    /// In a clip ([`Recomposer::clip`]), its track id, the same in every frame of the clip: an
    /// original's label id, `ringaug-<clip>-<k>` for the k-th insertion; `None` in a sample.
    pub track: Option<String>,
    /// In a clip, its velocity over the ground [v_x, v_y] in the sample's vehicle frame (m/s,
    /// nuScenes' `velocity`: the object's own motion, not relative to the ego), where known;
    /// `None` in a sample.
    pub velocity: Option<[f64; 2]>,
}

/// What placement did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Stats {
    /// Positions drawn.
    pub tried: usize,
    /// Objects inserted.
    pub placed: usize,
    /// Insertions wanted (N_re).
    pub wanted: usize,
    /// Valid freespace cells the positions were drawn from.
    pub freespace_cells: usize,
    /// The occlusion threshold τ_o of this sample.
    pub occlusion_threshold: f64,
    /// Rejections by reason.
    pub rejected: BTreeMap<String, usize>,
    /// Rig motions drawn ([`RigConfig::max_draws`](crate::RigConfig) at most); the last one
    /// drawn is the sample's unless `rig_nominal`.
    pub rig_draws: usize,
    /// No motion drawn met `max_unobserved`: the sample keeps the nominal rig.
    pub rig_nominal: bool,
    /// Largest share of unobserved pixels over the cameras of the kept motion (0 for the nominal
    /// rig).
    pub rig_unobserved: f64,
}

/// A recomposed ring sample.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Its key.
    pub key: SampleKey,
    /// Segment of the scene.
    pub segment: String,
    /// Frame of the scene.
    pub frame: usize,
    /// Whether the scene is the empty one.
    pub empty: bool,
    /// Rig motion (the labels are in the moved rig's frame; the cameras keep their nominal
    /// calibration).
    pub motion: RigMotion,
    /// Cameras in Waymo's order: `ids` = 1 + the object's index in [`Sample::objects`];
    /// `observed` all true without rig perturbation, after it the pixels the re-render did not
    /// have to make up (its propagation fill).
    pub cameras: Vec<CameraRgbd>,
    /// Per camera, what each stage of the re-render gave (all zero without rig perturbation).
    pub rewarp: Vec<RewarpStats>,
    /// Labels: the scene's original movable objects (raw scenes), then the inserted ones.
    pub objects: Vec<SampleObject>,
    /// Placement statistics.
    pub stats: Stats,
    /// The scene's freespace map (where positions were drawn), if the frame has one.
    pub freespace: Option<ringaug_freespace::FreespaceMap>,
}

/// Makes samples from an opened database.
pub struct Recomposer {
    db: Database,
    cfg: RecomposeConfig,
    candidates: Candidates,
    /// The clips of the database ([`Recomposer::clip_frames`]).
    clips: Vec<Vec<usize>>,
    raster: RasterParams,
    rewarp: RewarpParams,
    /// The rows of each camera a moved rig is re-rendered in ([`Recomposer::with_rendered_rows`]);
    /// all when `None`.
    rendered_rows: Option<RowsOf>,
    /// The GPU that re-renders moved rigs, if one was attached ([`Recomposer::with_gpu`]).
    #[cfg(feature = "gpu")]
    gpu: Option<std::sync::Arc<crate::gpu::GpuRewarp>>,
}

/// A planned insertion: the database object and its new box.
#[derive(Clone, Debug)]
pub(crate) struct Plan {
    pub(crate) object: usize,
    pub(crate) box3: Box3,
}

/// The sample being composed: per camera the images, and per object its pixel bookkeeping.
pub(crate) struct Canvas {
    pub(crate) cameras: Vec<CameraRgbd>,
    pub(crate) objects: Vec<SampleObject>,
    /// Per object: pixels it would cover unoccluded, per camera (inserted) or its stored mask
    /// pixels (originals).
    pub(crate) area: Vec<Vec<usize>>,
    /// Per object: pixels taken from it by later insertions.
    pub(crate) taken: Vec<usize>,
}

pub(crate) fn reject(stats: &mut Stats, reason: &str) {
    *stats.rejected.entry(reason.to_string()).or_default() += 1;
}

impl Recomposer {
    /// A recomposer over `db` with settings `cfg` (validated here).
    pub fn new(db: Database, cfg: RecomposeConfig) -> Result<Self, RecomposeError> {
        cfg.validate()?;
        let db = db.with_model_cache(cfg.model_cache_mb.saturating_mul(1 << 20));
        let candidates = Candidates::new(db.objects(), cfg.sparse_only);
        let clips = crate::store::clip_frames(db.frames(), cfg.clip.len, cfg.clip.stride);
        let raster = RasterParams {
            max_triangle_px: cfg.max_triangle_px as f32,
            max_footprint_px: cfg.max_footprint_px as f32,
            ..RasterParams::default()
        };
        Ok(Self {
            db,
            cfg,
            candidates,
            clips,
            raster,
            rewarp: RewarpParams::default(),
            rendered_rows: None,
            #[cfg(feature = "gpu")]
            gpu: None,
        })
    }

    /// Under a rig motion, re-render only rows `rows(camera)` of each camera (its working
    /// camera: intrinsics and size): the other rows of a moved camera come out black, without
    /// depth and unobserved, and `max_unobserved` is taken over these rows. For a consumer that
    /// reads only those rows, e.g. an export at a smaller size ([`RowsOf`]); a sample is then a
    /// function of the key, the settings and the rows.
    pub fn with_rendered_rows(mut self, rows: RowsOf) -> Self {
        self.rendered_rows = Some(rows);
        self
    }

    /// The rows of `cam` a moved rig is re-rendered in (clamped to the camera; all of them when
    /// none were set or the set ones are empty there).
    pub(crate) fn rows_of(&self, cam: &PinholeCamera) -> Range<usize> {
        let h = cam.height_px as usize;
        match &self.rendered_rows {
            Some(f) => {
                let r = f(cam);
                let (a, b) = (r.start.min(h), r.end.min(h));
                if a < b { a..b } else { 0..h }
            }
            None => 0..h,
        }
    }

    /// Re-render moved rigs on `gpu` instead of the CPU. The GPU path agrees with the CPU path
    /// within its stated tolerance, not to the byte: a sample is then a function of the key,
    /// the settings and the renderer.
    #[cfg(feature = "gpu")]
    pub fn with_gpu(mut self, gpu: std::sync::Arc<crate::gpu::GpuRewarp>) -> Self {
        self.gpu = Some(gpu);
        self
    }

    /// The database.
    pub fn database(&self) -> &Database {
        &self.db
    }

    /// The settings.
    pub fn config(&self) -> &RecomposeConfig {
        &self.cfg
    }

    /// The objects insertion may use.
    pub(crate) fn candidates(&self) -> &Candidates {
        &self.candidates
    }

    /// Samples per epoch: the frames of the scene database.
    pub fn len(&self) -> usize {
        self.db.frames().len()
    }

    /// Whether the scene database is empty (never, for an opened database).
    pub fn is_empty(&self) -> bool {
        self.db.frames().is_empty()
    }

    /// Whether sample `key` uses the empty scene: within each block of `mix_block`
    /// consecutive indices exactly `round(r_empty · mix_block)` do, in a shuffled order.
    pub fn is_empty_scene(&self, key: &SampleKey) -> bool {
        self.empty_in_block(key.block_rng(Stream::Mix, self.cfg.mix_block as u64), key.index)
    }

    /// Whether item `index` of its block of `mix_block` is an empty scene: `round(r_empty ·
    /// mix_block)` slots of the block are, in the order `rng` (the block's mix stream) shuffles.
    pub(crate) fn empty_in_block(&self, mut rng: rand_pcg::Pcg64, index: u64) -> bool {
        let block = self.cfg.mix_block;
        let n_empty = (self.cfg.r_empty * block as f64).round() as usize;
        let mut slots: Vec<bool> = (0..block).map(|i| i < n_empty).collect();
        slots.shuffle(&mut rng);
        slots[(index % block as u64) as usize]
    }

    /// The database frame indices of each clip of the settings' `[recompose.clip]` length and
    /// stride ([`clip_frames`](crate::store::clip_frames)), cut once when the recomposer opens.
    pub fn clip_frames(&self) -> &[Vec<usize>] {
        &self.clips
    }

    /// Whether frame `index` may give its raw scene (`raw_scenes`).
    pub(crate) fn raw_allowed(&self, index: usize) -> bool {
        match self.cfg.raw_scenes {
            RawScenes::All => true,
            RawScenes::FullyAnnotated => {
                self.db.frames().get(index).is_some_and(|&(s, _)| self.db.segments()[s].fully_annotated)
            }
        }
    }

    /// The sample of `key`.
    pub fn sample(&self, key: SampleKey) -> Result<Sample, RecomposeError> {
        let frames = self.db.frames().len();
        let index = usize::try_from(key.index)
            .ok()
            .filter(|i| *i < frames)
            .ok_or(RecomposeError::IndexOutOfRange { index: key.index, frames })?;
        let empty = self.is_empty_scene(&key) || !self.raw_allowed(index);
        let scene = self.db.load_scene_of(index, empty, self.cfg.camera_subset())?;
        let mut stats = Stats {
            occlusion_threshold: *self
                .cfg
                .occlusion_thresholds
                .choose(&mut key.rng(Stream::Occlusion))
                .unwrap_or(&0.5),
            ..Stats::default()
        };
        let total = key.rng(Stream::Count).random_range(self.cfg.min_objects..=self.cfg.max_objects);
        let area = mask_areas(&scene);
        stats.wanted = total.saturating_sub(self.counted_originals(&scene, &area));
        let plans = self.plan(&key, &scene, &mut stats);
        let (segment, frame, freespace) = (scene.segment.clone(), scene.frame, scene.freespace.clone());
        let ground = scene.ground;
        let mut canvas = Canvas::new(scene, area);
        self.insert(&mut canvas, plans, &mut stats)?;
        let Canvas { mut cameras, mut objects, area, .. } = canvas;
        let mut rewarp = vec![RewarpStats::default(); cameras.len()];
        let motion =
            self.move_rig(&key, index, &ground, &mut cameras, &mut rewarp, &mut objects, &mut stats)?;
        finish_labels(&cameras, &mut objects, &area);
        Ok(Sample { key, segment, frame, empty, motion, cameras, rewarp, objects, stats, freespace })
    }

    /// Stage C: the rig motion. Motions are drawn from the key until one leaves at most
    /// `max_unobserved` of every camera unobserved (in the rows re-rendered), at most
    /// `max_draws` of them; then the cameras are the re-render and the labels move into the moved
    /// rig's frame. When none meets the bound the sample keeps the nominal rig.
    #[allow(clippy::too_many_arguments)]
    fn move_rig(
        &self,
        key: &SampleKey,
        index: usize,
        ground: &GroundPlane,
        cameras: &mut [CameraRgbd],
        rewarp: &mut [RewarpStats],
        objects: &mut [SampleObject],
        stats: &mut Stats,
    ) -> Result<RigMotion, RecomposeError> {
        let cfg = &self.cfg.rig;
        let mut statics: Option<Vec<(f64, CameraRgbd)>> = None;
        for motion in RigMotion::draws(key, cfg).take(cfg.max_draws) {
            stats.rig_draws += 1;
            if motion.is_identity() {
                return Ok(motion);
            }
            let statics = match &mut statics {
                Some(s) => s,
                None => statics.insert(self.neighbour_statics(index)?),
            };
            // A motion some camera already refuses is not rendered to the end.
            let Some(warped) = self.rewarp_frame(&motion, statics, ground, cameras, objects)? else {
                continue;
            };
            let worst = self.worst_unobserved(&warped, cameras, 0.0);
            if worst <= cfg.max_unobserved {
                stats.rig_unobserved = worst;
                apply_motion(&motion, warped, cameras, rewarp, objects);
                return Ok(motion);
            }
        }
        stats.rig_nominal = true;
        Ok(RigMotion::default())
    }

    /// The cameras of one frame re-rendered from the rig moved by `motion`, from the frame's own
    /// cameras, then from `statics` (its neighbouring frames' static views, re-sorted here
    /// nearest to the moved rig first); `None` when a camera leaves more than `max_unobserved`
    /// of its rows unobserved (the CPU path stops there; the GPU path renders every camera and
    /// leaves the test to [`Self::worst_unobserved`]).
    pub(crate) fn rewarp_frame(
        &self,
        motion: &RigMotion,
        statics: &mut [(f64, CameraRgbd)],
        ground: &GroundPlane,
        cameras: &[CameraRgbd],
        objects: &[SampleObject],
    ) -> Result<Option<Vec<Rewarped>>, RecomposeError> {
        // Nearest to the moved rig first.
        let origin = motion.vehicle_from_moved().translation();
        for s in statics.iter_mut() {
            s.0 = (s.1.cam.vehicle_from_camera.translation() - origin).length();
        }
        statics.sort_by(|a, b| a.0.total_cmp(&b.0));
        let neighbours: Vec<RgbdView> = statics.iter().map(|(_, v)| v.view()).collect();
        let views: Vec<RgbdView> = cameras
            .iter()
            .map(|c| RgbdView { cam: &c.cam, rgb: &c.rgb, depth: &c.depth, ids: &c.ids })
            .collect();
        let boxes: Vec<Box3> = objects.iter().map(|o| o.box3).collect();
        let frames =
            Neighbours { views: &neighbours, objects: &boxes, decimation: self.cfg.rig.neighbour_decimation };
        self.rewarp_ring(&views, &frames, motion, ground)
    }

    /// The largest share of unobserved pixels over `warped` (the re-render of `cameras`), in
    /// their rendered rows, and `worst`.
    pub(crate) fn worst_unobserved(&self, warped: &[Rewarped], cameras: &[CameraRgbd], worst: f64) -> f64 {
        warped
            .iter()
            .zip(cameras)
            .map(|(w, c)| w.unobserved_share(c.cam.width_px as usize, self.rows_of(&c.cam)))
            .fold(worst, f64::max)
    }

    /// The static scenes of the frames `neighbour_stride`, 2·`neighbour_stride`, … up to
    /// `neighbour_frames` strides before and after database frame `index` in its segment, each
    /// camera with its distance key (set per motion).
    pub(crate) fn neighbour_statics(&self, index: usize) -> Result<Vec<(f64, CameraRgbd)>, RecomposeError> {
        let cfg = &self.cfg.rig;
        let frames = self.db.frames();
        let Some(&(seg, at)) = frames.get(index) else { return Ok(Vec::new()) };
        let mut out = Vec::new();
        for k in 1..=cfg.neighbour_frames {
            let step = k * cfg.neighbour_stride;
            for f in [at.checked_sub(step), Some(at + step)].into_iter().flatten() {
                // Frames of a segment are consecutive in the database's list.
                let Some(j) = (index + f).checked_sub(at).filter(|j| frames.get(*j) == Some(&(seg, f)))
                else {
                    continue;
                };
                let views =
                    self.db.static_views_of(j, index, cfg.neighbour_decimation, self.cfg.camera_subset())?;
                out.extend(views.into_iter().map(|v| (0.0, v)));
            }
        }
        Ok(out)
    }

    /// The ring re-rendered from the rig moved by `motion`, on the attached GPU or the CPU;
    /// `None` when the CPU path finds a camera beyond `max_unobserved`.
    fn rewarp_ring(
        &self,
        views: &[RgbdView],
        neighbours: &Neighbours,
        motion: &RigMotion,
        ground: &GroundPlane,
    ) -> Result<Option<Vec<Rewarped>>, RecomposeError> {
        #[cfg(feature = "gpu")]
        if let Some(gpu) = &self.gpu {
            return Ok(Some(gpu.rewarp_ring_with(views, neighbours, motion, ground, &self.rewarp)?));
        }
        let rows: Vec<Range<usize>> = views.iter().map(|v| self.rows_of(v.cam)).collect();
        let bound = self.cfg.rig.max_unobserved;
        Ok(rewarp_ring_within(views, neighbours, motion, ground, &self.rewarp, &rows, bound)?)
    }

    /// The scene's own objects that count towards a sample's object total: those within
    /// `max_range_m` that some camera sees (mask pixels in the stored scene).
    pub(crate) fn counted_originals(&self, scene: &Scene, area: &[Vec<usize>]) -> usize {
        scene
            .movable
            .iter()
            .zip(area)
            .filter(|((_, b, _), a)| {
                a.iter().any(|n| *n > 0) && b.center.coords.truncate().length() <= self.cfg.max_range_m
            })
            .count()
    }

    /// Stage A: positions, objects, boxes; the footprint and collision tests, in draw order,
    /// until `stats.wanted` boxes stand or the attempts run out.
    fn plan(&self, key: &SampleKey, scene: &Scene, stats: &mut Stats) -> Vec<Plan> {
        let mut plans: Vec<Plan> = Vec::new();
        let Some((map, cells)) = self.placement_cells(scene, stats) else { return plans };
        let attempts = (stats.wanted as f64 * self.cfg.attempt_factor).ceil() as usize;
        let (mut pos_rng, mut obj_rng) = (key.rng(Stream::Position), key.rng(Stream::Object));
        let objects = self.db.objects();
        while stats.tried < attempts && plans.len() < stats.wanted {
            stats.tried += 1;
            let target = draw_position(map, &cells, &mut pos_rng);
            let Some(object) = self.candidates.choose(objects, target, &self.cfg, &mut obj_rng) else {
                reject(stats, "no_object");
                continue;
            };
            let b = placed_box(&objects[object], target, &scene.ground, self.cfg.view_rule);
            if !on_freespace(map, &b, self.cfg.footprint) {
                reject(stats, "off_freespace");
                continue;
            }
            let m = self.cfg.collision_margin_m;
            if scene.movable.iter().any(|(_, o, _)| collides(&b, o, m))
                || scene.unlabelled.iter().any(|o| collides(&b, o, m))
                || plans.iter().any(|p| collides(&b, &p.box3, m))
            {
                reject(stats, "collision");
                continue;
            }
            plans.push(Plan { object, box3: b });
        }
        plans
    }

    /// The freespace map of `scene` and the cells positions are drawn from (recorded in
    /// `stats`), or `None` when nothing is to be placed: none wanted, or no map or no cell to
    /// draw from (each recorded as the rejection of every wanted insertion).
    pub(crate) fn placement_cells<'s>(
        &self,
        scene: &'s Scene,
        stats: &mut Stats,
    ) -> Option<(&'s ringaug_freespace::FreespaceMap, Vec<(usize, usize)>)> {
        let Some(map) = &scene.freespace else {
            if stats.wanted > 0 {
                stats.rejected.insert("no_freespace_map".into(), stats.wanted);
            }
            return None;
        };
        let mut cells = sampling_cells(map, &self.cfg);
        if self.cfg.camera_subset().is_some() {
            // A rig of fewer cameras than the map was built for: only where one of them sees the
            // ground.
            cells.retain(|&(r, c)| {
                let (x, y) = map.cell_center(r, c);
                let p = scene.ground.ground_point(x, y);
                scene.cameras.iter().any(|k| k.cam.sees(p))
            });
        }
        stats.freespace_cells = cells.len();
        if stats.wanted == 0 {
            return None;
        }
        if cells.is_empty() {
            stats.rejected.insert("no_freespace".into(), stats.wanted);
            return None;
        }
        Some((map, cells))
    }

    /// Stage B: near → far, render each planned object into every camera, apply the occlusion
    /// filter over all cameras together, and composite the survivors with a per-pixel z-test.
    fn insert(
        &self,
        canvas: &mut Canvas,
        mut plans: Vec<Plan>,
        stats: &mut Stats,
    ) -> Result<(), RecomposeError> {
        plans.sort_by(|a, b| range_of(&a.box3).total_cmp(&range_of(&b.box3)));
        let tau = stats.occlusion_threshold;
        let previews: Vec<PinholeCamera> = canvas.cameras.iter().map(|c| preview_camera(&c.cam)).collect();
        for plan in plans {
            let model = self.db.model(plan.object)?;
            // A quick look first, at a quarter of the resolution and a coarse level of detail: an
            // object hidden far beyond τ_o there is rejected without its full render. (With
            // τ_o + margin ≥ 1 the look could only reject on the coarse silhouettes' excess.)
            if tau + PREVIEW_MARGIN < 1.0 {
                let mut preview = self.render_object(&model, &plan.box3, &previews, PREVIEW_FOOTPRINT_PX);
                let test = self.occlusion(canvas, &mut preview, PREVIEW_SCALE);
                if let Err(reason) = self.judge(&[(&*canvas, &test)], tau + PREVIEW_MARGIN)
                    && reason != "not_visible"
                {
                    reject(stats, reason);
                    continue;
                }
            }
            let cams: Vec<PinholeCamera> = canvas.cameras.iter().map(|c| c.cam).collect();
            let mut renders = self.render_object(&model, &plan.box3, &cams, LOD_MAX_FOOTPRINT_PX);
            let test = self.occlusion(canvas, &mut renders, 1);
            match self.judge(&[(&*canvas, &test)], tau) {
                Err(reason) => reject(stats, reason),
                Ok(()) => {
                    canvas.accept(self.inserted_object(plan.object, plan.box3), &renders, test);
                    stats.placed += 1;
                }
            }
        }
        Ok(())
    }

    /// Database object `object` rendered at `box3` into each of `cams` that can see it, at the
    /// level of detail whose source pixel covers up to `max_footprint_px`.
    pub(crate) fn render_object(
        &self,
        model: &ObjectLevels,
        box3: &Box3,
        cams: &[PinholeCamera],
        max_footprint_px: f32,
    ) -> Vec<Option<ObjectImage>> {
        cams.iter()
            .map(|cam| {
                let camera_from_box = cam.camera_from_vehicle() * box3.frame_from_box();
                sees_box(cam, box3)
                    .then(|| render_object_lod(model, cam, &camera_from_box, &self.raster, max_footprint_px))
                    .flatten()
            })
            .collect()
    }

    /// The label of database object `object` inserted at `box3` (its pixels come later).
    pub(crate) fn inserted_object(&self, object: usize, box3: Box3) -> SampleObject {
        let o = &self.db.objects()[object];
        let seg = &self.db.segments()[o.segment];
        SampleObject {
            class: o.class,
            box3,
            inserted: true,
            source: Some(Source {
                segment: seg.name.clone(),
                frame: o.record.frame,
                track_id: o.record.track_id.clone(),
            }),
            db_object: Some(object),
            visible: 0.0,
            per_camera: Vec::new(),
            track: None,
            velocity: None,
        }
    }

    /// The occlusion figures of a candidate: own pixels per camera, the share hidden by what is
    /// already there, and the pixels it would take from each object present. `renders` are at
    /// 1/`scale` of the canvas resolution: each of their pixels tests the canvas pixel under its
    /// centre and stands for `scale²` canvas pixels. At full resolution, the covered pixels that
    /// something already there hides are marked in `renders` by a negative 1/z, for
    /// [`Canvas::accept`].
    pub(crate) fn occlusion(
        &self,
        canvas: &Canvas,
        renders: &mut [Option<ObjectImage>],
        scale: usize,
    ) -> Occlusion {
        let mut t = Occlusion { own: vec![0; canvas.cameras.len()], ..Occlusion::default() };
        let weight = scale * scale;
        for (k, (cam, r)) in canvas.cameras.iter().zip(renders).enumerate() {
            let Some(r) = r else { continue };
            let (w, h) = (cam.cam.width_px as usize, cam.cam.height_px as usize);
            let (x0, y0) = (r.x0, r.y0);
            for (row, zs) in r.inv_depth.chunks_exact_mut(r.width.max(1)).enumerate() {
                let y = ((y0 + row) * scale + scale / 2).min(h - 1);
                for (col, iz) in zs.iter_mut().enumerate() {
                    if *iz <= 0.0 {
                        continue;
                    }
                    let x = ((x0 + col) * scale + scale / 2).min(w - 1);
                    let i = y * w + x;
                    t.own[k] += weight;
                    if Canvas::nearer(&canvas.objects, cam, i, 1.0 / *iz, &self.cfg) {
                        t.hidden += weight;
                        if scale == 1 {
                            *iz = -*iz;
                        }
                    } else if cam.ids[i] != 0 {
                        *t.takes.entry(usize::from(cam.ids[i]) - 1).or_default() += weight;
                    }
                }
            }
        }
        t
    }

    /// The occlusion filter at threshold `tau` over the figures of one candidate in one or more
    /// canvases (a sample's, or each frame's of a clip): at least `min_pixels` own pixels in one
    /// of them; its own pixels and the hidden ones summed over all of them; and in each, the
    /// pixels it would take from each object present against that object's pixels there.
    pub(crate) fn judge(&self, tests: &[(&Canvas, &Occlusion)], tau: f64) -> Result<(), &'static str> {
        let own_in = |t: &Occlusion| t.own.iter().sum::<usize>();
        let own: usize = tests.iter().map(|(_, t)| own_in(t)).sum();
        let hidden: usize = tests.iter().map(|(_, t)| t.hidden).sum();
        if tests.iter().map(|(_, t)| own_in(t)).max().unwrap_or(0) < self.cfg.min_pixels {
            return Err("not_visible");
        }
        if hidden as f64 > tau * own as f64 {
            return Err("occluded");
        }
        for (canvas, t) in tests {
            for (&j, &n) in &t.takes {
                let area: usize = canvas.area[j].iter().sum();
                if (canvas.taken[j] + n) as f64 > tau * area as f64 {
                    return Err("occludes_other");
                }
            }
        }
        Ok(())
    }
}

/// BEV range of a box from the vehicle origin.
pub(crate) fn range_of(b: &Box3) -> f64 {
    b.center.coords.truncate().length()
}

/// The preview of the occlusion filter renders at 1/`PREVIEW_SCALE` of the resolution ...
pub(crate) const PREVIEW_SCALE: usize = 4;
/// ... the level of detail whose source pixel covers up to this many preview pixels ...
pub(crate) const PREVIEW_FOOTPRINT_PX: f32 = 4.0;
/// ... and rejects only beyond τ_o plus this margin (coarse silhouettes are a little larger).
pub(crate) const PREVIEW_MARGIN: f64 = 0.15;

/// The occlusion figures of one candidate.
#[derive(Default)]
pub(crate) struct Occlusion {
    /// Per camera of the canvas.
    own: Vec<usize>,
    hidden: usize,
    takes: BTreeMap<usize, usize>,
}

/// `cam` at 1/[`PREVIEW_SCALE`] of its resolution (pixel k of the preview spans the canvas
/// pixels [k·s, (k+1)·s)).
pub(crate) fn preview_camera(cam: &PinholeCamera) -> PinholeCamera {
    let s = PREVIEW_SCALE as u32;
    cam.resized_cropped(1.0 / f64::from(s), 0.0, 0.0, cam.width_px.div_ceil(s), cam.height_px.div_ceil(s))
}

/// Whether any part of the box can be in front of the camera and inside its image.
fn sees_box(cam: &PinholeCamera, b: &Box3) -> bool {
    let cfv = cam.camera_from_vehicle();
    let corners = b.corners().map(|p| {
        let q = cfv * p;
        [q.x(), q.y(), q.z()]
    });
    hull_pixel_rect(&corners, 0.1, cam).is_some_and(|r| overlaps_image(r, cam, 0.0))
}

/// Per object of the scene, its mask pixels in each camera of the scene (in its order).
pub(crate) fn mask_areas(scene: &Scene) -> Vec<Vec<usize>> {
    let n = scene.movable.len();
    let mut area = vec![vec![0usize; scene.cameras.len()]; n];
    if n == 0 {
        return area;
    }
    for (k, c) in scene.cameras.iter().enumerate() {
        for_each_nonzero(&c.ids, |_, m| {
            if usize::from(m) <= n {
                area[usize::from(m) - 1][k] += 1;
            }
        });
    }
    area
}

/// `f(index, value)` for every non-zero value of `ids`, in order. Masks are mostly zero: blocks
/// of zeros are skipped with one test each.
#[inline]
fn for_each_nonzero(ids: &[u16], mut f: impl FnMut(usize, u16)) {
    const BLOCK: usize = 16;
    for (b, block) in ids.chunks(BLOCK).enumerate() {
        if block.iter().fold(0, |acc, v| acc | v) == 0 {
            continue;
        }
        for (i, &v) in block.iter().enumerate() {
            if v != 0 {
                f(b * BLOCK + i, v);
            }
        }
    }
}

impl Canvas {
    /// The canvas of `scene`, whose objects' pixels per camera are `area` ([`mask_areas`]).
    pub(crate) fn new(scene: Scene, area: Vec<Vec<usize>>) -> Self {
        let n = scene.movable.len();
        let cameras: Vec<CameraRgbd> = scene
            .cameras
            .into_iter()
            .map(|mut c| {
                // (An empty scene's mask is all zero.)
                if !scene.empty {
                    for m in &mut c.ids {
                        if usize::from(*m) > n {
                            *m = 0;
                        }
                    }
                }
                c
            })
            .collect();
        let objects = scene
            .movable
            .into_iter()
            .map(|(class, box3, _)| SampleObject {
                class,
                box3,
                inserted: false,
                source: None,
                db_object: None,
                visible: 0.0,
                per_camera: Vec::new(),
                track: None,
                velocity: None,
            })
            .collect();
        Self { cameras, objects, area, taken: vec![0; n] }
    }

    /// Whether pixel `i` of `cam` shows something nearer than depth `z`. The scene's depth
    /// (and an original object's) is estimated, so it hides only when nearer by more than the
    /// tolerance; an inserted object's depth is exact.
    fn nearer(objects: &[SampleObject], cam: &CameraRgbd, i: usize, z: f32, cfg: &RecomposeConfig) -> bool {
        let d = cam.depth[i];
        if d <= 0.0 {
            return false;
        }
        let estimated = cam.ids[i] == 0 || !objects[usize::from(cam.ids[i]) - 1].inserted;
        let tol = if estimated {
            (cfg.depth_tolerance_m + cfg.depth_tolerance_ratio * f64::from(z)) as f32
        } else {
            0.0
        };
        d + tol < z
    }

    /// Add an object that passed the filter and draw the pixels of it that the filter found
    /// unhidden (1/z > 0; hidden ones it marked negative).
    pub(crate) fn accept(&mut self, object: SampleObject, renders: &[Option<ObjectImage>], test: Occlusion) {
        self.objects.push(object);
        let id = u16::try_from(self.objects.len()).unwrap_or(u16::MAX);
        self.area.push(test.own);
        self.taken.push(0);
        for (&j, &n) in &test.takes {
            self.taken[j] += n;
        }
        for (cam, r) in self.cameras.iter_mut().zip(renders) {
            let Some(r) = r else { continue };
            let (w, rw) = (cam.cam.width_px as usize, r.width);
            let row_of = |row: usize| &r.inv_depth[row * rw..(row + 1) * rw];
            for row in 0..r.height {
                let zs = row_of(row);
                // The rows above and below; outside the rectangle counts as uncovered.
                let (up, down) =
                    ((row > 0).then(|| row_of(row - 1)), (row + 1 < r.height).then(|| row_of(row + 1)));
                let colours = &r.rgb[row * rw..(row + 1) * rw];
                let at = (r.y0 + row) * w + r.x0;
                let depth = &mut cam.depth[at..at + rw];
                let ids = &mut cam.ids[at..at + rw];
                let rgb = &mut cam.rgb[at * 3..(at + rw) * 3];
                for col in 0..rw {
                    let iz = zs[col];
                    if iz <= 0.0 {
                        continue;
                    }
                    // Silhouette pixels (a covered pixel with an uncovered 4-neighbour, outside
                    // the rectangle counting as uncovered) are half covered on average: blended
                    // with what lies behind, as a camera integrates them, instead of a cut-out
                    // edge. (A hidden neighbour is covered.)
                    let edge = col == 0
                        || col + 1 == rw
                        || zs[col - 1] == 0.0
                        || zs[col + 1] == 0.0
                        || up.is_none_or(|u| u[col] == 0.0)
                        || down.is_none_or(|d| d[col] == 0.0);
                    let px = &mut rgb[col * 3..col * 3 + 3];
                    if edge {
                        for (p, o) in px.iter_mut().zip(colours[col]) {
                            *p = (u16::from(*p) + u16::from(o)).div_ceil(2) as u8;
                        }
                    } else {
                        px.copy_from_slice(&colours[col]);
                    }
                    depth[col] = 1.0 / iz;
                    ids[col] = id;
                }
            }
        }
    }
}

/// Take the re-render of a kept `motion` into the frame: its cameras' pixels and stages, and
/// the labels (boxes and velocities) in the moved rig's frame, which the detector takes for its
/// vehicle frame.
pub(crate) fn apply_motion(
    motion: &RigMotion,
    warped: Vec<Rewarped>,
    cameras: &mut [CameraRgbd],
    rewarp: &mut [RewarpStats],
    objects: &mut [SampleObject],
) {
    for ((c, r), w) in cameras.iter_mut().zip(rewarp.iter_mut()).zip(warped) {
        (c.rgb, c.depth.data, c.ids.data, c.observed, *r) = (w.rgb, w.depth, w.ids, w.observed, w.stats);
    }
    let moved_from_vehicle = motion.vehicle_from_moved().inverse();
    for o in objects.iter_mut() {
        o.box3 = motion.move_box(&o.box3).cast_frame();
        if let Some([x, y]) = o.velocity {
            let v = moved_from_vehicle.rotation() * ringaug_geometry::DVec3::new(x, y, 0.0);
            o.velocity = Some([v.x, v.y]);
        }
    }
}

/// The rows of a camera to re-render, from the camera (see [`Recomposer::with_rendered_rows`]).
pub type RowsOf = std::sync::Arc<dyn Fn(&PinholeCamera) -> Range<usize> + Send + Sync>;

/// Per object and camera: the final pixels, their 2D box and visible fractions.
pub(crate) fn finish_labels(cameras: &[CameraRgbd], objects: &mut [SampleObject], area: &[Vec<usize>]) {
    let n = objects.len();
    // Per object, per camera: (x0, y0, x1, y1, pixels).
    let mut boxes = vec![vec![(u32::MAX, u32::MAX, 0u32, 0u32, 0usize); cameras.len()]; n];
    for (ci, cam) in cameras.iter().enumerate() {
        let w = cam.cam.width_px as usize;
        for (y, row) in cam.ids.chunks_exact(w.max(1)).enumerate() {
            // An object's pixels come in runs along a row: one update a run.
            let mut run: Option<(u16, usize, usize)> = None;
            let mut close = |run: Option<(u16, usize, usize)>| {
                let Some((id, x0, x1)) = run else { return };
                if usize::from(id) > n {
                    return;
                }
                let (x0, x1, y) = (x0 as u32, x1 as u32, y as u32);
                let b = &mut boxes[usize::from(id) - 1][ci];
                *b = (b.0.min(x0), b.1.min(y), b.2.max(x1), b.3.max(y + 1), b.4 + (x1 - x0) as usize);
            };
            for_each_nonzero(row, |x, id| match run {
                Some((r, _, ref mut x1)) if r == id && *x1 == x => *x1 = x + 1,
                _ => close(run.replace((id, x, x + 1))),
            });
            close(run);
        }
    }
    for (k, o) in objects.iter_mut().enumerate() {
        let total: usize = area[k].iter().sum();
        let seen: usize = boxes[k].iter().map(|b| b.4).sum();
        // After rig motion the denominators are the nominal ones: an object can grow past them (a
        // forward shift) or enter a camera that did not see it (a roll), so the fractions are
        // capped at 1 and a camera without a nominal area takes the overall fraction.
        let visible = if total > 0 { (seen as f64 / total as f64).min(1.0) } else { 0.0 };
        o.visible = visible;
        o.per_camera = cameras
            .iter()
            .enumerate()
            .filter_map(|(ci, cam)| {
                let (x0, y0, x1, y1, px) = boxes[k][ci];
                let a = area[k][ci];
                (px > 0).then(|| {
                    (
                        cam.name,
                        CameraView {
                            bbox2d: [x0, y0, x1, y1],
                            pixels: px,
                            visible: if a > 0 { (px as f64 / a as f64).min(1.0) } else { visible },
                        },
                    )
                })
            })
            .collect();
    }
}

/// The `ringaug sample --json` document of a sample (`docs/formats.md`).
#[derive(Serialize)]
pub struct SampleJson<'a> {
    /// Key.
    pub key: SampleKey,
    /// Scene.
    pub scene: SceneJson<'a>,
    /// Rig motion.
    pub rig: RigMotion,
    /// Cameras.
    pub cameras: Vec<CameraJson>,
    /// Objects.
    pub objects: Vec<ObjectJson<'a>>,
    /// Statistics.
    pub stats: &'a Stats,
}

/// The scene block.
#[derive(Serialize)]
pub struct SceneJson<'a> {
    /// Segment.
    pub segment: &'a str,
    /// Frame.
    pub frame: usize,
    /// Empty scene.
    pub empty: bool,
}

/// One camera.
#[derive(Serialize)]
pub struct CameraJson {
    /// Name.
    pub name: &'static str,
    /// Width (px).
    pub width: u32,
    /// Height (px).
    pub height: u32,
    /// Intrinsics, 4×4.
    pub cam2img: [[f64; 4]; 4],
    /// Pose of the OpenCV camera frame in the vehicle frame, 4×4 (nominal: the detector's
    /// calibration, also after rig perturbation).
    pub vehicle_from_camera: [[f64; 4]; 4],
    /// Share of the pixels some source pixel explains (1 without rig perturbation).
    pub observed: f64,
    /// Pixels per re-render stage.
    pub rewarp: RewarpStats,
}

/// One object.
#[derive(Serialize)]
pub struct ObjectJson<'a> {
    /// `vehicle`, `pedestrian`, `cyclist`.
    pub class: &'static str,
    /// [x, y, z, length, width, height, yaw], centre, vehicle frame.
    #[serde(rename = "box")]
    pub box_waymo: [f64; 7],
    /// [x, y, z_bottom, l, w, h, yaw]: mmdet3d's LiDAR-box convention.
    pub box_mmdet3d: [f64; 7],
    /// Inserted.
    pub inserted: bool,
    /// Provenance, null for original objects.
    pub source: Option<&'a Source>,
    /// Visible fraction.
    pub visible: f64,
    /// Per camera.
    pub per_camera: BTreeMap<&'static str, &'a CameraView>,
    /// Track id (clips only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub track: Option<&'a str>,
    /// Velocity [v_x, v_y] in the vehicle frame (m/s; clips only, null where unknown).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity: Option<Option<[f64; 2]>>,
}

impl Sample {
    /// The rig of its cameras, at their nominal calibration (the moved rig is
    /// [`RigMotion::moved_rig`] of it); an error only where `cameras` were emptied or doubled.
    pub fn rig(&self) -> Result<Rig, ringaug_core::RigError> {
        Rig::of_views(&self.cameras)
    }

    /// The JSON document.
    pub fn to_json(&self) -> SampleJson<'_> {
        SampleJson {
            key: self.key,
            scene: SceneJson { segment: &self.segment, frame: self.frame, empty: self.empty },
            rig: self.motion,
            cameras: self
                .cameras
                .iter()
                .zip(&self.rewarp)
                .map(|(c, r)| CameraJson {
                    name: c.name.as_str(),
                    width: c.cam.width_px,
                    height: c.cam.height_px,
                    cam2img: c.cam.cam2img(),
                    vehicle_from_camera: c.cam.vehicle_from_camera.to_rows(),
                    observed: c.observed.iter().filter(|o| **o).count() as f64
                        / c.observed.len().max(1) as f64,
                    rewarp: *r,
                })
                .collect(),
            objects: self
                .objects
                .iter()
                .map(|o| ObjectJson {
                    class: o.class.as_str(),
                    box_waymo: o.box3.to_waymo_array(),
                    box_mmdet3d: MmdetBox::from(&o.box3).to_array(),
                    inserted: o.inserted,
                    source: o.source.as_ref(),
                    visible: o.visible,
                    per_camera: o.per_camera.iter().map(|(n, v)| (n.as_str(), v)).collect(),
                    track: o.track.as_deref(),
                    velocity: o.track.is_some().then_some(o.velocity),
                })
                .collect(),
            stats: &self.stats,
        }
    }
}
