//! Reading the scene and object databases that `ringaug build` wrote (`docs/formats.md`).
//!
//! [`Database::open`] reads the manifest and every segment's JSON indexes once and checks that
//! the packs exist; scenes are read per sample ([`Database::load_scene`]: JPEG, 16-bit PNG depth
//! and masks; an empty scene's own image and depth, or an older database's patch pasted over the
//! raw scene), and object models on first use, then shared while among the most recently used
//! ([`Database::model`]).

use crate::error::RecomposeError;
use crate::models::ModelCache;
use crate::raster::{ObjectLevels, box_pixel_range};
use image::ImageFormat;
use rayon::prelude::*;
use ringaug_core::grid::{Grid, dilate_mask};
use ringaug_core::{CameraName, CameraRgbd, ObjectClass, Rig, RigError};
use ringaug_db::Manifest;
use ringaug_db::model::{ModelParams, ObjectModel};
use ringaug_db::pack::{Blob, parse_npy, read_blob, read_json};
use ringaug_db::records::{
    CameraRecord, FrameRecord, LabelRecord, ObjectIndex, ObjectRecord, REMOVAL_DILATION_PX, SceneIndex,
    sparse_label_frames,
};
use ringaug_freespace::{FreespaceMap, GroundPlane};
use ringaug_geometry::{Box3, Global, PinholeCamera, PinholeIntrinsics, Pixel, Rigid3, Vehicle};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Every `div`-th pixel of every `div`-th row of `cam` (pixel (c, r) is the source's pixel
/// (div·c, div·r), whose centre the decimated camera's intrinsics keep).
fn decimated(cam: &CameraRgbd, div: usize) -> CameraRgbd {
    let div = div.max(1);
    let (w, h) = (cam.cam.width_px as usize, cam.cam.height_px as usize);
    let (dw, dh) = (w.div_ceil(div), h.div_ceil(div));
    let mut rgb = Vec::with_capacity(dw * dh * 3);
    let mut depth = Vec::with_capacity(dw * dh);
    for r in (0..h).step_by(div) {
        for c in (0..w).step_by(div) {
            let i = r * w + c;
            rgb.extend_from_slice(&cam.rgb[i * 3..i * 3 + 3]);
            depth.push(cam.depth[i]);
        }
    }
    // Source pixel centre div·c + ½ maps to c + ½: scale 1/div, offset ½ − ½/div.
    let s = 1.0 / div as f64;
    let shift = -(0.5 - 0.5 * s);
    let pinhole = cam.cam.resized_cropped(s, shift, shift, dw as u32, dh as u32);
    CameraRgbd::new(cam.name, pinhole, rgb, depth, vec![0; dw * dh])
}

/// A neighbouring frame's pixel whose point lies within this distance of a movable object's box
/// is no source of the re-render (m): the masks miss a rim of some objects.
pub const STATIC_BOX_MARGIN_M: f64 = 0.3;

/// Mark every pixel of `cam` that shows a movable object as no source (depth −1): its mask
/// grown as the empty scenes grow it, and every point inside one of `boxes`.
fn cut_movers(cam: &mut CameraRgbd, boxes: &[Box3]) {
    let (w, h) = (cam.cam.width_px as usize, cam.cam.height_px as usize);
    let mask = Grid { width: w, height: h, data: cam.ids.iter().map(|m| u8::from(*m != 0)).collect() };
    let mut cut = dilate_mask(&mask, REMOVAL_DILATION_PX).data;
    for b in boxes {
        // Only the pixels of the box's projected hull can show a point inside it.
        let Some([x0, y0, x1, y1]) = box_pixel_range(b, &cam.cam, 0.1) else { continue };
        let box_from_camera = b.frame_from_box().inverse().then_from(&cam.cam.vehicle_from_camera);
        for y in y0..y1 {
            for x in x0..x1 {
                let i = y * w + x;
                let d = f64::from(cam.depth[i]);
                if cut[i] != 0 || d <= 0.0 {
                    continue;
                }
                let q = box_from_camera * cam.cam.unproject(Pixel::new(x as f64 + 0.5, y as f64 + 0.5), d);
                if b.contains_local(q) {
                    cut[i] = 1;
                }
            }
        }
    }
    for (d, c) in cam.depth.iter_mut().zip(&cut) {
        if *c != 0 {
            *d = -1.0;
        }
    }
}

/// One object of the object database, with what placement needs precomputed.
#[derive(Clone, Debug)]
pub struct DbObject {
    /// Index of its segment in [`Database::segments`].
    pub segment: usize,
    /// The stored record.
    pub record: ObjectRecord,
    /// Class.
    pub class: ObjectClass,
    /// Box at its source frame (vehicle frame).
    pub box3: Box3,
    /// BEV distance of the box centre from the source vehicle origin (m).
    pub range_m: f64,
    /// Bearing of the box centre in the source vehicle frame (rad, atan2(y, x)).
    pub bearing: f64,
}

/// One segment of the database.
#[derive(Clone, Debug)]
pub struct DbSegment {
    /// Segment id.
    pub name: String,
    /// `scenes/<segment>.json`.
    pub scenes: SceneIndex,
    /// Whether the segment keeps all its annotations (sparse supervision).
    pub fully_annotated: bool,
    /// A sparsely annotated segment's annotations (track id → the one frame it is labelled in,
    /// [`sparse_label_frames`]); `None` when every label is one.
    pub sparse_labels: Option<BTreeMap<String, usize>>,
    /// How its object meshes are rebuilt.
    pub mesh: ModelParams,
}

pub use crate::models::DEFAULT_MODEL_CACHE_BYTES;

/// An opened database.
pub struct Database {
    root: PathBuf,
    manifest: Manifest,
    segments: Vec<DbSegment>,
    frames: Vec<(usize, usize)>,
    objects: Vec<DbObject>,
    models: ModelCache,
}

/// A loaded scene: one frame, raw or empty.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Segment id.
    pub segment: String,
    /// Frame index in the segment.
    pub frame: usize,
    /// Whether the objects are removed.
    pub empty: bool,
    /// Cameras in Waymo's order.
    pub cameras: Vec<CameraRgbd>,
    /// Ground plane (vehicle frame).
    pub ground: GroundPlane,
    /// Freespace map, if the frame has LiDAR.
    pub freespace: Option<FreespaceMap>,
    /// The movable labels (mask id k = `movable[k − 1]`); empty in an empty scene. In a sparsely
    /// annotated segment only its annotations ([`DbSegment::sparse_labels`]).
    pub movable: Vec<(ObjectClass, Box3, String)>,
    /// The movable objects of a sparsely annotated raw scene that carry no annotation: their
    /// pixels stay in the images as unlabelled content (mask 0), their boxes still keep
    /// insertions away.
    pub unlabelled: Vec<Box3>,
}

impl Scene {
    /// The rig of its cameras (their names and pinholes, in order); a scene the database loads
    /// has one ([`Database::load_scene_of`] refuses a frame of no camera or one camera twice), so
    /// an error only where `cameras` were emptied or doubled since.
    pub fn rig(&self) -> Result<Rig, RigError> {
        Rig::of_views(&self.cameras)
    }
}

fn parse_class(s: &str) -> ObjectClass {
    ObjectClass::parse(s).unwrap_or(ObjectClass::Unknown)
}

/// The working pinhole of a stored camera.
pub fn pinhole_of(c: &CameraRecord) -> Result<PinholeCamera, String> {
    let k = &c.cam2img;
    let intrinsics = PinholeIntrinsics { f_x_px: k[0][0], f_y_px: k[1][1], c_x_px: k[0][2], c_y_px: k[1][2] };
    if !(intrinsics.f_x_px > 0.0
        && intrinsics.f_y_px > 0.0
        && intrinsics.c_x_px.is_finite()
        && intrinsics.c_y_px.is_finite())
    {
        return Err(format!("cam2img {k:?} is not a pinhole"));
    }
    let flat: Vec<f64> = c.vehicle_from_camera.iter().flatten().copied().collect();
    let pose = Rigid3::try_from_row_major(&flat).map_err(|e| format!("vehicle_from_camera: {e}"))?;
    if c.width == 0 || c.height == 0 {
        return Err(format!("size {}x{}", c.width, c.height));
    }
    Ok(PinholeCamera { intrinsics, width_px: c.width, height_px: c.height, vehicle_from_camera: pose })
}

impl Database {
    /// Open the database at `root`: manifest (format version checked), every segment's
    /// indexes, and the packs' presence.
    pub fn open(root: &Path) -> Result<Self, RecomposeError> {
        if !Manifest::path(root).exists() {
            return Err(RecomposeError::NotADatabase { path: root.to_path_buf() });
        }
        let manifest = Manifest::load(root)?;
        let mut segments = Vec::new();
        let mut objects = Vec::new();
        for (si, entry) in manifest.segments.iter().enumerate() {
            let file = |kind: &str, ext: &str| root.join(kind).join(format!("{}.{ext}", entry.segment));
            for p in [
                file("scenes", "json"),
                file("scenes", "pack"),
                file("objects", "json"),
                file("objects", "pack"),
            ] {
                if !p.exists() {
                    return Err(RecomposeError::MissingFile { path: p, segment: entry.segment.clone() });
                }
            }
            let scenes: SceneIndex = read_json(&file("scenes", "json"))?;
            let index: ObjectIndex = read_json(&file("objects", "json"))?;
            for record in index.objects {
                let box3 = Box3::from_waymo_array(record.box_waymo);
                let class = parse_class(&record.class);
                if !box3.is_valid() || !class.is_movable() {
                    return Err(RecomposeError::Corrupt {
                        path: file("objects", "json"),
                        segment: entry.segment.clone(),
                        item: format!("object {} of frame {}", record.track_id, record.frame),
                        message: format!("invalid box {:?} or class {:?}", record.box_waymo, record.class),
                    });
                }
                let c = box3.center.coords;
                objects.push(DbObject {
                    segment: si,
                    record,
                    class,
                    box3,
                    range_m: c.truncate().length(),
                    bearing: c.y.atan2(c.x),
                });
            }
            let mesh =
                ModelParams { max_depth_step: index.mesh_max_depth_step as f32, ..ModelParams::default() };
            let sparse_labels = (!index.fully_annotated).then(|| sparse_label_frames(&scenes.frames));
            segments.push(DbSegment {
                name: entry.segment.clone(),
                scenes,
                fully_annotated: index.fully_annotated,
                sparse_labels,
                mesh,
            });
        }
        let frames: Vec<(usize, usize)> = segments
            .iter()
            .enumerate()
            .flat_map(|(si, s)| (0..s.scenes.frames.len()).map(move |fi| (si, fi)))
            .collect();
        if frames.is_empty() {
            return Err(RecomposeError::NoFrames { path: root.to_path_buf() });
        }
        if objects.is_empty() {
            return Err(RecomposeError::NoObjects { path: root.to_path_buf(), segments: segments.len() });
        }
        let models = ModelCache::new(DEFAULT_MODEL_CACHE_BYTES);
        Ok(Self { root: root.to_path_buf(), manifest, segments, frames, objects, models })
    }

    /// The database folder.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The manifest.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// Segments, in the manifest's (sorted) order.
    pub fn segments(&self) -> &[DbSegment] {
        &self.segments
    }

    /// Frames of the scene database, as (segment, frame position); sample index i is frame i.
    pub fn frames(&self) -> &[(usize, usize)] {
        &self.frames
    }

    /// Objects of the object database.
    pub fn objects(&self) -> &[DbObject] {
        &self.objects
    }

    /// The stored record of frame `i` of the scene database.
    pub fn frame_record(&self, i: usize) -> Option<(&DbSegment, &FrameRecord)> {
        let (s, f) = *self.frames.get(i)?;
        let seg = &self.segments[s];
        Some((seg, &seg.scenes.frames[f]))
    }

    /// The scene pack of `seg`, and the error naming it and one of its items.
    fn scene_pack<'a>(
        &self,
        seg: &'a DbSegment,
    ) -> (PathBuf, impl Fn(String, String) -> RecomposeError + use<'a>) {
        let pack = self.pack("scenes", &seg.name);
        let path = pack.clone();
        let corrupt = move |item: String, message: String| RecomposeError::Corrupt {
            path: path.clone(),
            segment: seg.name.clone(),
            item,
            message,
        };
        (pack, corrupt)
    }

    fn pack(&self, kind: &str, segment: &str) -> PathBuf {
        self.root.join(kind).join(format!("{segment}.pack"))
    }

    /// Load frame `index` of the scene database, raw or empty, with every camera it has.
    pub fn load_scene(&self, index: usize, empty: bool) -> Result<Scene, RecomposeError> {
        self.load_scene_of(index, empty, None)
    }

    /// Load frame `index` of the scene database, raw or empty, with the cameras of `only` (in
    /// the database's order; `None`: all of them). Its labels are the frame's whatever the
    /// cameras: the masks of the cameras left out are not read.
    pub fn load_scene_of(
        &self,
        index: usize,
        empty: bool,
        only: Option<&[CameraName]>,
    ) -> Result<Scene, RecomposeError> {
        let Some((seg, rec)) = self.frame_record(index) else {
            return Err(RecomposeError::IndexOutOfRange { index: index as u64, frames: self.frames.len() });
        };
        let (pack, corrupt) = self.scene_pack(seg);
        let mut cameras = self
            .records_of(seg, rec, only)?
            .into_par_iter()
            .map(|c| self.load_camera(&pack, &seg.name, rec.index, c, empty))
            .collect::<Result<Vec<_>, _>>()?;
        Rig::of_views(&cameras).map_err(|source| self.rig_error(seg, rec, source))?;
        let [a, b, c, d] = rec.ground_plane;
        let mut ground = GroundPlane::from_coefficients(a, b, c, d).ok_or_else(|| {
            corrupt(format!("frame {}", rec.index), format!("ground plane {:?}", rec.ground_plane))
        })?;
        ground.fallback = rec.ground_fallback;
        let freespace = match &rec.freespace {
            None => None,
            Some(blob) => {
                let bytes = read_blob(&pack, blob)?;
                Some(
                    FreespaceMap::from_png_bytes(&bytes, seg.scenes.freespace_cell_m)
                        .map_err(|e| corrupt(format!("frame {} freespace map", rec.index), e.to_string()))?,
                )
            }
        };
        let (movable, unlabelled) = if empty {
            (Vec::new(), Vec::new())
        } else {
            annotated_only(movable_labels(&rec.labels), seg.sparse_labels.as_ref(), rec.index, &mut cameras)
        };
        Ok(Scene {
            segment: seg.name.clone(),
            frame: rec.index,
            empty,
            cameras,
            ground,
            freespace,
            movable,
            unlabelled,
        })
    }

    /// The rig of frame `index` of the scene database: its cameras that `only` names (all when
    /// `None`), in stored (Waymo's) order, each with its rectified pinhole, the rig its samples
    /// are rendered for. An error names a camera the frame lacks.
    pub fn rig(&self, index: usize, only: Option<&[CameraName]>) -> Result<Rig, RecomposeError> {
        let Some((seg, rec)) = self.frame_record(index) else {
            return Err(RecomposeError::IndexOutOfRange { index: index as u64, frames: self.frames.len() });
        };
        // A record's fields are the scene index's (the JSON), not the pack's.
        let corrupt = |item: String, message: String| RecomposeError::Corrupt {
            path: self.scene_index_path(seg),
            segment: seg.name.clone(),
            item,
            message,
        };
        let cameras = self
            .records_of(seg, rec, only)?
            .into_iter()
            .map(|c| {
                let item = format!("frame {} camera {}", rec.index, c.name);
                let name = CameraName::parse(&c.name)
                    .ok_or_else(|| corrupt(item.clone(), format!("unknown camera {:?}", c.name)))?;
                let cam = pinhole_of(c).map_err(|m| corrupt(format!("{item} calibration"), m))?;
                Ok((name, cam))
            })
            .collect::<Result<Vec<_>, RecomposeError>>()?;
        Rig::new(cameras).map_err(|source| self.rig_error(seg, rec, source))
    }

    fn rig_error(&self, seg: &DbSegment, rec: &FrameRecord, source: RigError) -> RecomposeError {
        RecomposeError::Rig {
            path: self.scene_index_path(seg),
            segment: seg.name.clone(),
            frame: rec.index,
            source,
        }
    }

    /// The scene index (JSON) of a segment.
    fn scene_index_path(&self, seg: &DbSegment) -> PathBuf {
        self.root.join("scenes").join(format!("{}.json", seg.name))
    }

    /// The camera records of `rec` that `only` names (all when `None`), in stored order; an error
    /// names a camera the frame lacks.
    fn records_of<'a>(
        &self,
        seg: &DbSegment,
        rec: &'a FrameRecord,
        only: Option<&[CameraName]>,
    ) -> Result<Vec<&'a CameraRecord>, RecomposeError> {
        let Some(only) = only else { return Ok(rec.cameras.iter().collect()) };
        if let Some(&camera) = only.iter().find(|n| !rec.cameras.iter().any(|c| c.name == n.as_str())) {
            return Err(RecomposeError::MissingCamera {
                path: self.scene_index_path(seg),
                segment: seg.name.clone(),
                frame: rec.index,
                camera,
            });
        }
        Ok(rec.cameras.iter().filter(|c| only.iter().any(|n| n.as_str() == c.name)).collect())
    }

    fn load_camera(
        &self,
        pack: &Path,
        segment: &str,
        frame: usize,
        c: &CameraRecord,
        empty: bool,
    ) -> Result<CameraRgbd, RecomposeError> {
        let item = |what: &str| format!("frame {frame} camera {} {what}", c.name);
        let corrupt = |what: &str, message: String| RecomposeError::Corrupt {
            path: pack.to_path_buf(),
            segment: segment.to_string(),
            item: item(what),
            message,
        };
        let name = CameraName::parse(&c.name)
            .ok_or_else(|| corrupt("name", format!("unknown camera {:?}", c.name)))?;
        let cam = pinhole_of(c).map_err(|m| corrupt("calibration", m))?;
        let (w, h) = (c.width as usize, c.height as usize);
        // An empty scene has no objects: its mask is not read.
        let mask = if empty {
            vec![0u16; w * h]
        } else {
            decode_u16(&read_blob(pack, &c.mask)?, w, h).map_err(|m| corrupt("mask", m))?
        };
        let patch = c.empty.as_ref().filter(|_| empty);
        if let Some(p) = patch
            && (p.x, p.y, p.width as usize, p.height as usize) == (0, 0, w, h)
        {
            // The whole empty scene (what `ringaug build` writes): the raw image is not read.
            let rgb = decode_rgb(&read_blob(pack, &p.rgb)?, w, h).map_err(|m| corrupt("empty image", m))?;
            let depth =
                decode_depth(&read_blob(pack, &p.depth)?, w, h).map_err(|m| corrupt("empty depth", m))?;
            return Ok(CameraRgbd::new(name, cam, rgb, depth, mask));
        }
        let mut rgb = decode_rgb(&read_blob(pack, &c.rgb)?, w, h).map_err(|m| corrupt("image", m))?;
        let mut depth = decode_depth(&read_blob(pack, &c.depth)?, w, h).map_err(|m| corrupt("depth", m))?;
        // A rectangle of the empty scene over the raw one (databases built before 2026-12-22).
        if let Some(p) = patch {
            let (pw, ph) = (p.width as usize, p.height as usize);
            if p.x as usize + pw > w || p.y as usize + ph > h {
                return Err(corrupt(
                    "empty patch",
                    format!("rectangle {pw}x{ph}+{}+{} leaves the image", p.x, p.y),
                ));
            }
            let prgb =
                decode_rgb(&read_blob(pack, &p.rgb)?, pw, ph).map_err(|m| corrupt("empty patch image", m))?;
            let pdepth = decode_depth(&read_blob(pack, &p.depth)?, pw, ph)
                .map_err(|m| corrupt("empty patch depth", m))?;
            for r in 0..ph {
                let dst = (p.y as usize + r) * w + p.x as usize;
                rgb[dst * 3..(dst + pw) * 3].copy_from_slice(&prgb[r * pw * 3..(r + 1) * pw * 3]);
                depth[dst..dst + pw].copy_from_slice(&pdepth[r * pw..(r + 1) * pw]);
            }
        }
        Ok(CameraRgbd::new(name, cam, rgb, depth, mask))
    }

    /// The static scene of frame `index` as re-render sources for frame `into` of the same
    /// segment: its raw cameras posed in `into`'s vehicle frame, every pixel of its movable
    /// objects (their masks grown as `ringaug build` grows them for the empty scenes, and any
    /// point inside a box grown by [`STATIC_BOX_MARGIN_M`]) at depth −1, "no source"; every
    /// `div`-th pixel of every `div`-th row (1: the working resolution).
    pub fn static_views(
        &self,
        index: usize,
        into: usize,
        div: usize,
    ) -> Result<Vec<CameraRgbd>, RecomposeError> {
        self.static_views_of(index, into, div, None)
    }

    /// [`Database::static_views`] of the cameras of `only` (all when `None`).
    pub fn static_views_of(
        &self,
        index: usize,
        into: usize,
        div: usize,
        only: Option<&[CameraName]>,
    ) -> Result<Vec<CameraRgbd>, RecomposeError> {
        let (Some((seg, rec)), Some((into_seg, _))) = (self.frame_record(index), self.frame_record(into))
        else {
            let bad = if self.frame_record(index).is_none() { index } else { into };
            return Err(RecomposeError::IndexOutOfRange { index: bad as u64, frames: self.frames.len() });
        };
        let (pack, corrupt) = self.scene_pack(seg);
        if seg.name != into_seg.name {
            return Err(corrupt(
                format!("frame {}", rec.index),
                format!("is no neighbour of a frame of segment {}", into_seg.name),
            ));
        }
        let into_from_this = self.pose(into)?.inverse().then_from(&self.pose(index)?);
        let boxes: Vec<Box3> =
            movable_labels(&rec.labels).into_iter().map(|(_, b, _)| b.grown(STATIC_BOX_MARGIN_M)).collect();
        self.records_of(seg, rec, only)?
            .into_par_iter()
            .map(|c| {
                let mut cam = self.load_camera(&pack, &seg.name, rec.index, c, false)?;
                cut_movers(&mut cam, &boxes);
                let mut view = decimated(&cam, div);
                view.cam.vehicle_from_camera = into_from_this.then_from(&cam.cam.vehicle_from_camera);
                Ok(view)
            })
            .collect()
    }

    /// The pose of database frame `index` (`global_from_vehicle`), checked to be rigid.
    pub fn pose(&self, index: usize) -> Result<Rigid3<Global, Vehicle>, RecomposeError> {
        let Some((seg, rec)) = self.frame_record(index) else {
            return Err(RecomposeError::IndexOutOfRange { index: index as u64, frames: self.frames.len() });
        };
        let m: Vec<f64> = rec.global_from_vehicle.iter().flatten().copied().collect();
        Rigid3::<Global, Vehicle>::try_from_row_major(&m)
            .map_err(|e| (self.scene_pack(seg).1)(format!("frame {} pose", rec.index), e.to_string()))
    }

    /// The point model of object `i` and its levels of detail ([`ObjectLevels`]): the model read
    /// and checked on first use, then shared while it stays among the most recently used (at
    /// most [`Database::with_model_cache`] bytes of models); each level meshed when first drawn.
    pub fn model(&self, i: usize) -> Result<Arc<ObjectLevels>, RecomposeError> {
        self.models.get(i, || {
            let source = self.read_model(i)?;
            Ok(ObjectLevels::new(source, self.segments[self.objects[i].segment].mesh))
        })
    }

    /// The database holding at most `bytes` of object models in memory (their levels of detail
    /// built so far included; the model last read always stays). Default: 256 MiB.
    pub fn with_model_cache(self, bytes: usize) -> Self {
        Self { models: self.models.with_budget(bytes), ..self }
    }

    /// The object models held in memory and their bytes.
    pub fn models_held(&self) -> (usize, usize) {
        self.models.held()
    }

    fn read_model(&self, i: usize) -> Result<ObjectModel, RecomposeError> {
        let o = &self.objects[i];
        let segment = &self.segments[o.segment].name;
        let pack = self.pack("objects", segment);
        let corrupt = |what: &str, message: String| RecomposeError::Corrupt {
            path: pack.clone(),
            segment: segment.clone(),
            item: format!("object {} of frame {}: {what}", o.record.track_id, o.record.frame),
            message,
        };
        let load = |blob: &Blob,
                    what: &str,
                    descr: &str,
                    cols: Option<usize>|
         -> Result<(Vec<u8>, usize), RecomposeError> {
            let bytes = read_blob(&pack, blob)?;
            let npy = parse_npy(&bytes).map_err(|m| corrupt(what, m))?;
            let rows = match (npy.shape.as_slice(), cols) {
                (&[n], None) => n,
                (&[n, k], Some(c)) if k == c => n,
                (s, _) => return Err(corrupt(what, format!("shape {s:?}"))),
            };
            if npy.descr != descr {
                return Err(corrupt(what, format!("dtype {} instead of {descr}", npy.descr)));
            }
            Ok((npy.data.to_vec(), rows))
        };
        let (pts, n) = load(&o.record.points, "points", "<f4", Some(3))?;
        let (cols, nc) = load(&o.record.colours, "colours", "|u1", Some(3))?;
        let (feet, nf) = load(&o.record.footprints, "footprints", "<f4", None)?;
        let (pix, np) = load(&o.record.pixels, "pixels", "<u2", Some(3))?;
        if nc != n || nf != n || np != n {
            return Err(corrupt(
                "model",
                format!("{n} points but {nc} colours, {nf} footprints and {np} pixels"),
            ));
        }
        let f32s = |b: &[u8]| -> Vec<f32> {
            b.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
        };
        let p = f32s(&pts);
        let points: Vec<[f32; 3]> = p.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        if points.iter().flatten().any(|v| !v.is_finite()) {
            return Err(corrupt("points", "non-finite coordinate".into()));
        }
        let colours: Vec<[u8; 3]> = cols.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let footprints_m = f32s(&feet);
        if footprints_m.iter().any(|f| !(f.is_finite() && *f >= 0.0)) {
            return Err(corrupt("footprints", "negative or non-finite footprint".into()));
        }
        let p16: Vec<u16> = pix.chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]])).collect();
        let pixels: Vec<[u16; 3]> = p16.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        if let Some(bad) = pixels.iter().find(|p| p[0] >= 5) {
            return Err(corrupt("pixels", format!("camera index {} (0..5)", bad[0])));
        }
        // Each source pixel lies in its camera's working image (the mesh is built on that grid).
        let frame = self.segments[o.segment].scenes.frames.iter().find(|f| f.index == o.record.frame);
        let Some(frame) = frame else {
            return Err(corrupt("model", "its frame is not in the scene index".into()));
        };
        let size = |k: u16| frame.cameras.get(usize::from(k)).map(|c| (c.width, c.height));
        let outside =
            |p: &&[u16; 3]| size(p[0]).is_none_or(|(w, h)| u32::from(p[1]) >= w || u32::from(p[2]) >= h);
        if let Some(bad) = pixels.iter().find(outside) {
            return Err(corrupt(
                "pixels",
                format!(
                    "pixel (column {}, row {}) outside camera {}'s image {:?}",
                    bad[1],
                    bad[2],
                    bad[0],
                    size(bad[0])
                ),
            ));
        }
        // Not meshed here: the mesh of each level is built when the level is first drawn.
        Ok(ObjectModel {
            rim: Vec::new(),
            points,
            colours,
            footprints_m,
            pixels,
            triangles: Vec::new(),
            rectified_pixels: o.record.figures.rectified_pixels,
        })
    }
}

/// The labels of `movable` that are annotations of `frame` under `sparse` (all when `None`), and
/// the boxes of the others; the masks renumbered to match (an unannotated object's pixels → 0).
fn annotated_only(
    movable: Vec<(ObjectClass, Box3, String)>,
    sparse: Option<&BTreeMap<String, usize>>,
    frame: usize,
    cameras: &mut [CameraRgbd],
) -> (Vec<(ObjectClass, Box3, String)>, Vec<Box3>) {
    let Some(sparse) = sparse else { return (movable, Vec::new()) };
    let keep: Vec<bool> = movable.iter().map(|(_, _, id)| sparse.get(id) == Some(&frame)).collect();
    if keep.iter().all(|k| *k) {
        return (movable, Vec::new());
    }
    // Old mask id k (1-based) → new id, 0 for a dropped label; ids beyond the labels stay as
    // they are (the canvas clears them).
    let mut renumber = Vec::with_capacity(keep.len() + 1);
    renumber.push(0u16);
    let mut next = 0u16;
    for k in &keep {
        renumber.push(if *k {
            next += 1;
            next
        } else {
            0
        });
    }
    for c in cameras.iter_mut() {
        for m in c.ids.iter_mut().filter(|m| **m != 0) {
            if let Some(&r) = renumber.get(usize::from(*m)) {
                *m = r;
            }
        }
    }
    let (kept, dropped): (Vec<_>, Vec<_>) = movable.into_iter().zip(keep).partition(|(_, k)| *k);
    (kept.into_iter().map(|(l, _)| l).collect(), dropped.into_iter().map(|((_, b, _), _)| b).collect())
}

/// The movable labels of a frame, in stored order (mask id k = entry k − 1).
pub fn movable_labels(labels: &[LabelRecord]) -> Vec<(ObjectClass, Box3, String)> {
    labels
        .iter()
        .map(|l| (parse_class(&l.class), Box3::from_waymo_array(l.box_waymo), l.id.clone()))
        .filter(|(c, _, _)| c.is_movable())
        .collect()
}

fn decode_rgb(bytes: &[u8], w: usize, h: usize) -> Result<Vec<u8>, String> {
    let img = ringaug_core::jpeg::decode(bytes).map_err(|e| e.to_string())?;
    if (img.width() as usize, img.height() as usize) != (w, h) {
        return Err(format!("{}x{} instead of {w}x{h}", img.width(), img.height()));
    }
    Ok(img.into_raw())
}

fn decode_u16(bytes: &[u8], w: usize, h: usize) -> Result<Vec<u16>, String> {
    let img = image::load_from_memory_with_format(bytes, ImageFormat::Png).map_err(|e| e.to_string())?;
    let image::DynamicImage::ImageLuma16(g) = img else {
        return Err(format!("expected a 16-bit grey PNG, got {:?}", img.color()));
    };
    if (g.width() as usize, g.height() as usize) != (w, h) {
        return Err(format!("{}x{} instead of {w}x{h}", g.width(), g.height()));
    }
    Ok(g.into_raw())
}

/// A depth PNG (16-bit grey, m × 256) as metres, decoded row by row straight into f32 (no
/// intermediate u16 image).
fn decode_depth(bytes: &[u8], w: usize, h: usize) -> Result<Vec<f32>, String> {
    let e = |e: png::DecodingError| e.to_string();
    let mut reader = png::Decoder::new(std::io::Cursor::new(bytes)).read_info().map_err(e)?;
    let info = reader.info();
    if (info.color_type, info.bit_depth) != (png::ColorType::Grayscale, png::BitDepth::Sixteen) {
        return Err(format!("expected a 16-bit grey PNG, got {:?} {:?}", info.color_type, info.bit_depth));
    }
    if (info.width as usize, info.height as usize) != (w, h) {
        return Err(format!("{}x{} instead of {w}x{h}", info.width, info.height));
    }
    let mut out = Vec::with_capacity(w * h);
    while let Some(row) = reader.next_row().map_err(e)? {
        out.extend(row.data().chunks_exact(2).map(|b| f32::from(u16::from_be_bytes([b[0], b[1]])) / 256.0));
    }
    if out.len() != w * h {
        return Err(format!("{} depth values instead of {}", out.len(), w * h));
    }
    Ok(out)
}

/// The clips of a database: each segment's frames cut into windows of `len` frames `stride`
/// apart that tile it (a segment of n frames gives ⌊n / (len·stride)⌋·stride clips; the frames
/// after the last whole tile are in none), segments in the database's order. `frames` is
/// [`Database::frames`]: (segment, position in it), each segment's positions 0, 1, … in a run.
/// Each clip is its database frame indices.
pub fn clip_frames(frames: &[(usize, usize)], len: usize, stride: usize) -> Vec<Vec<usize>> {
    let tile = len * stride;
    let mut out = Vec::new();
    let mut start = 0;
    while start < frames.len() {
        let seg = frames[start].0;
        let n = frames[start..].iter().take_while(|(s, _)| *s == seg).count();
        for base in (0..n.saturating_sub(tile - 1)).step_by(tile) {
            for offset in 0..stride {
                out.push((0..len).map(|j| start + base + offset + j * stride).collect());
            }
        }
        start += n;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clips_tile_each_segment() {
        // Segment 0: 10 frames; segment 1: 4 frames.
        let mut frames: Vec<(usize, usize)> = (0..10).map(|f| (0, f)).collect();
        frames.extend((0..4).map(|f| (1, f)));
        let c = clip_frames(&frames, 4, 1);
        assert_eq!(c, vec![vec![0, 1, 2, 3], vec![4, 5, 6, 7], vec![10, 11, 12, 13]]);
        let c = clip_frames(&frames, 2, 2);
        // Tiles of 4 frames: [0, 2], [1, 3], [4, 6], [5, 7] of segment 0; [0, 2], [1, 3] of
        // segment 1.
        assert_eq!(c, vec![vec![0, 2], vec![1, 3], vec![4, 6], vec![5, 7], vec![10, 12], vec![11, 13]]);
        assert!(clip_frames(&frames, 11, 1).is_empty());
        assert_eq!(clip_frames(&frames, 1, 1).len(), 14);
    }
}
