//! `ringaug epochs`: E epochs of recomposed samples written for mmdet3d's PETR, resumable and
//! shardable (docs/formats.md, "Epochs").
//!
//! [`run_epochs`] reads as its stages: the run's identity (database, settings, seed, size)
//! checked against the folder's manifest; stale temporaries of killed runs removed; the samples
//! of this shard that have no part file yet recomposed and written (five views, then the
//! sample's info entry as `parts/epoch_EEE/IIIIII.json`, last, so a part marks a finished
//! sample); then, once every part of every shard exists, the info files assembled.
//!
//! With clips (`--clip-len L`, [`EpochsJob::clips`]) the unit is a clip: its L frames' views,
//! then one part `parts/epoch_EEE/clip_CCCCCC.json` holding the L frames' entries in time order;
//! the info files hold the clips in a shuffled order, each clip's frames consecutive and in time
//! order, none left out (a temporal loader follows `prev`/`next`).
//!
//! Every file is written to a temporary sibling and renamed, and a finished sample is never
//! written again, so a run killed at any moment and started again gives the same tree as an
//! uninterrupted one; the tree does not depend on `jobs` either (each sample is a function of
//! its key; the order in an info file is drawn from (seed, epoch)).

use crate::error::{ExportError, io};
use crate::infos::{
    CamInstance, CameraMap, ClipInfo, Images, InfoFile, InfoSample, Instance, MetaInfo, SampleMeta,
};
use crate::layout::{Size, ViewLayout};
use crate::views::{ViewOptions, lay_out_view, write_view};
use rand::seq::SliceRandom;
use rayon::prelude::*;
use ringaug_core::CameraRgbd;
use ringaug_core::encode::write_atomic;
use ringaug_geometry::Box3;
use ringaug_recompose::{
    Clip, ClipFrame, ClipKey, RawScenes, RecomposeConfig, Recomposer, RigMotion, Sample, SampleKey,
    SampleObject, Stream,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

/// The format tag of an epochs folder.
pub const FORMAT: &str = "ringaug-epochs-1";

/// The paper's supervision stages.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// Full labels: the settings as they are.
    Full,
    /// Sparse pre-training: empty scenes only, `sparse_keep` objects only.
    Pretrain,
    /// Fine-tuning: raw scenes of the fully annotated segments, empty scenes of all, the
    /// annotated objects (the sparse annotations and every object of the fully annotated
    /// segments: the paper's DB_obj = DB_obj^sparse ∪ DB_obj^raw).
    Finetune,
}

impl Stage {
    /// The recomposition settings of this stage; the sparse stages need a database built with
    /// `--sparse`.
    pub fn apply(self, cfg: &mut RecomposeConfig, db_sparse: bool) -> Result<(), ExportError> {
        if self != Self::Full && !db_sparse {
            return Err(ExportError::Invalid(format!(
                "--stage {} needs a database built with `ringaug build --sparse` (this one keeps every label)",
                self.as_str()
            )));
        }
        match self {
            Self::Full => {}
            Self::Pretrain => {
                cfg.r_empty = 1.0;
                cfg.sparse_only = true;
            }
            Self::Finetune => {
                cfg.raw_scenes = RawScenes::FullyAnnotated;
                // The other objects of a sparsely annotated segment carry no annotation: a
                // sparse set does not have them to insert.
                cfg.sparse_only = true;
            }
        }
        Ok(())
    }

    /// Its name on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Full => "full",
            Self::Pretrain => "pretrain",
            Self::Finetune => "finetune",
        }
    }
}

pub use ringaug_core::Shard;

/// What to write.
#[derive(Clone, Debug)]
pub struct EpochsJob {
    /// Output folder.
    pub out: PathBuf,
    /// Epochs.
    pub epochs: u64,
    /// Seed.
    pub seed: u64,
    /// This process's shard.
    pub shard: Shard,
    /// Worker threads (≥ 1).
    pub jobs: usize,
    /// Supervision stage (already applied to the recomposer's settings).
    pub stage: Stage,
    /// Views.
    pub views: ViewOptions,
    /// Write clips of the recomposer's `[recompose.clip]` length instead of single samples.
    pub clips: bool,
}

/// What makes two runs the same run: a folder holds one.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RunIdentity {
    /// [`FORMAT`].
    pub format: String,
    /// Hash of the database's indexes (db.json, scenes/*.json, objects/*.json).
    pub database: String,
    /// Samples per epoch (the scene database's frames; with clips, clips × their length).
    pub samples_per_epoch: usize,
    /// With clips: frames per clip.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clip_len: Option<usize>,
    /// With clips: clips per epoch (the unit of work and of the part files).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clips_per_epoch: Option<usize>,
    /// Seed.
    pub seed: u64,
    /// Epochs.
    pub epochs: u64,
    /// Stage.
    pub stage: Stage,
    /// Views.
    pub views: ViewOptions,
    /// The resolved `[recompose]` settings.
    pub config: serde_json::Value,
}

/// `manifest.json` of an epochs folder.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct EpochsManifest {
    /// The run.
    pub identity: RunIdentity,
    /// The database folder as given to the first run.
    pub database_path: String,
    /// Per shard (`I/N`): samples it owns and how many were finished when it last stopped.
    pub shards: BTreeMap<String, ShardStatus>,
    /// Once assembled: the info files and what they hold.
    pub infos: Option<InfosSummary>,
}

/// One shard's progress.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub struct ShardStatus {
    /// Samples it owns.
    pub samples: usize,
    /// Finished (part file written) when it stopped.
    pub finished: usize,
}

/// What the assembled info files hold.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub struct InfosSummary {
    /// Samples per epoch file (after dropping those without labels).
    pub samples_per_epoch: Vec<usize>,
    /// Samples without any label, left out of the info files (mmdet3d would replace them by
    /// random others).
    pub dropped_without_labels: usize,
    /// Labels in all epochs.
    pub instances: usize,
}

/// Progress of a run (the CLI draws a bar).
pub trait Progress: Sync {
    /// `total` samples to write in this shard, `done` of them already finished.
    fn start(&self, total: usize, done: usize);
    /// One more sample written.
    fn advance(&self);
}

/// No progress report.
pub struct Quiet;

impl Progress for Quiet {
    fn start(&self, _: usize, _: usize) {}
    fn advance(&self) {}
}

/// What a run did.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct EpochsReport {
    /// Samples this shard owns.
    pub shard_samples: usize,
    /// Written now.
    pub written: usize,
    /// Finished by an earlier run.
    pub resumed: usize,
    /// Whether the info files were assembled (every shard finished).
    pub assembled: Option<InfosSummary>,
}

/// The part of unit `index` of `epoch`: a sample, or with clips a clip.
fn part_path(out: &Path, epoch: u64, index: u64, clips: bool) -> PathBuf {
    let sub = if clips { format!("clip_{index:06}") } else { format!("{index:06}") };
    out.join(format!("parts/epoch_{epoch:03}/{sub}.json"))
}

/// The part of unit `index` of `epoch` of the run `id`.
fn part_of(out: &Path, id: &RunIdentity, epoch: u64, index: u64) -> PathBuf {
    part_path(out, epoch, index, id.clip_len.is_some())
}

/// Units of work per epoch: samples, or clips.
fn units_per_epoch(id: &RunIdentity) -> u64 {
    id.clips_per_epoch.unwrap_or(id.samples_per_epoch) as u64
}

fn manifest_path(out: &Path) -> PathBuf {
    out.join("manifest.json")
}

fn shard_path(out: &Path, shard: Shard) -> PathBuf {
    out.join(format!("shards/{}-of-{}.json", shard.index, shard.count))
}

/// The identity of the run `job` over `recomposer`'s database.
pub fn identity(recomposer: &Recomposer, job: &EpochsJob) -> Result<RunIdentity, ExportError> {
    let root = recomposer.database().root();
    let (clip_len, clips) = if job.clips {
        let len = recomposer.config().clip.len;
        let n = recomposer.clip_frames().len();
        if n == 0 {
            return Err(ExportError::Invalid(format!(
                "{}: no segment holds a clip of {len} frames {} apart (recompose.clip.len, recompose.clip.stride)",
                root.display(),
                recomposer.config().clip.stride
            )));
        }
        (Some(len), Some(n))
    } else {
        (None, None)
    };
    Ok(RunIdentity {
        format: FORMAT.into(),
        database: database_identity(root)?,
        samples_per_epoch: clips.zip(clip_len).map_or(recomposer.len(), |(n, l)| n * l),
        clip_len,
        clips_per_epoch: clips,
        seed: job.seed,
        epochs: job.epochs,
        stage: job.stage,
        views: job.views,
        config: serde_json::to_value(recomposer.config())
            .map_err(|e| ExportError::Invalid(format!("settings: {e}")))?,
    })
}

/// Write every sample of `job`'s shard that is not written yet; assemble the info files when
/// every shard is done.
pub fn run_epochs(
    recomposer: &Recomposer,
    job: &EpochsJob,
    progress: &dyn Progress,
) -> Result<EpochsReport, ExportError> {
    if job.epochs == 0 {
        return Err(ExportError::Invalid("--epochs must be at least 1".into()));
    }
    let id = identity(recomposer, job)?;
    let db_path = recomposer.database().root().display().to_string();
    let manifest = open_manifest(&job.out, &id, &db_path)?;
    remove_stale_temporaries(&job.out)?;
    let n = units_per_epoch(&id);
    let mine: Vec<(u64, u64)> = (0..job.epochs)
        .flat_map(|e| (0..n).map(move |i| (e, i)))
        .filter(|(e, i)| job.shard.owns(e * n + i))
        .collect();
    let todo: Vec<(u64, u64)> =
        mine.iter().copied().filter(|(e, i)| !part_of(&job.out, &id, *e, *i).exists()).collect();
    progress.start(mine.len(), mine.len() - todo.len());
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(job.jobs.max(1))
        .build()
        .map_err(|e| ExportError::Invalid(format!("thread pool: {e}")))?;
    let failed = AtomicBool::new(false);
    let result = pool.install(|| {
        todo.par_iter().with_max_len(1).try_for_each(|&(e, i)| {
            if failed.load(Ordering::Relaxed) {
                return Ok(());
            }
            let r = if job.clips {
                write_clip(recomposer, job, e, i)
            } else {
                write_sample(recomposer, job, e, i)
            };
            if r.is_err() {
                failed.store(true, Ordering::Relaxed);
            } else {
                progress.advance();
            }
            r
        })
    });
    let finished = mine.iter().filter(|(e, i)| part_of(&job.out, &id, *e, *i).exists()).count();
    let assembled = locked(&job.out, || {
        write_json(&shard_path(&job.out, job.shard), &ShardStatus { samples: mine.len(), finished })?;
        result?;
        if missing(&job.out, &id).is_none() { assemble(&job.out, manifest).map(Some) } else { Ok(None) }
    })?;
    Ok(EpochsReport {
        shard_samples: mine.len(),
        written: todo.len(),
        resumed: mine.len() - todo.len(),
        assembled,
    })
}

/// `--merge`: assemble the info files of a folder whose shards are all finished.
pub fn merge(out: &Path) -> Result<InfosSummary, ExportError> {
    let path = manifest_path(out);
    if !path.exists() {
        return Err(ExportError::Invalid(format!(
            "{}: no manifest (not a `ringaug epochs` folder)",
            out.display()
        )));
    }
    let manifest: EpochsManifest = read_json(&path)?;
    if let Some((m, total, e, i)) = missing(out, &manifest.identity) {
        return Err(ExportError::Incomplete { missing: m, total, first_epoch: e, first_index: i });
    }
    remove_stale_temporaries(out)?;
    locked(out, || assemble(out, manifest))
}

/// (missing, total, first missing epoch, index), or None when every part exists.
fn missing(out: &Path, id: &RunIdentity) -> Option<(usize, usize, u64, u64)> {
    let n = units_per_epoch(id);
    let absent: Vec<(u64, u64)> = (0..id.epochs)
        .flat_map(|e| (0..n).map(move |i| (e, i)))
        .filter(|(e, i)| !part_of(out, id, *e, *i).exists())
        .collect();
    let first = absent.first()?;
    Some((absent.len(), (id.epochs * n) as usize, first.0, first.1))
}

/// The manifest of `out`: created for a new folder; an existing one must describe this run.
fn open_manifest(out: &Path, id: &RunIdentity, db_path: &str) -> Result<EpochsManifest, ExportError> {
    let path = manifest_path(out);
    if path.exists() {
        let m: EpochsManifest = read_json(&path)?;
        check_identity(&path, &m.identity, id)?;
        return Ok(m);
    }
    std::fs::create_dir_all(out).map_err(io(out))?;
    let m = EpochsManifest {
        identity: id.clone(),
        database_path: db_path.to_string(),
        shards: BTreeMap::new(),
        infos: None,
    };
    write_json(&path, &m)?;
    Ok(m)
}

/// The first field that differs, as an error naming it.
fn check_identity(path: &Path, found: &RunIdentity, expected: &RunIdentity) -> Result<(), ExportError> {
    let (f, e) = (serde_json::to_value(found), serde_json::to_value(expected));
    let (Ok(serde_json::Value::Object(f)), Ok(serde_json::Value::Object(e))) = (f, e) else {
        return Err(ExportError::Invalid("run identity does not serialise".into()));
    };
    // Every key of either (a key only one run writes, such as `clip_len`, differs too).
    let keys = e.keys().chain(f.keys().filter(|k| !e.contains_key(*k)));
    for k in keys {
        let (w, v) = (
            f.get(k).cloned().unwrap_or(serde_json::Value::Null),
            &e.get(k).cloned().unwrap_or(serde_json::Value::Null),
        );
        if &w != v {
            let what =
                if k == "database" { "the database (its indexes' hash)".to_string() } else { k.clone() };
            return Err(ExportError::Mismatch {
                path: path.to_path_buf(),
                what,
                found: short(&w),
                expected: short(v),
            });
        }
    }
    Ok(())
}

fn short(v: &serde_json::Value) -> String {
    let s = v.to_string();
    if s.chars().count() > 120 { s.chars().take(117).collect::<String>() + "..." } else { s }
}

/// The rows of each working camera that views of `size` read: the only rows an epoch needs
/// re-rendered under a rig motion ([`Recomposer::with_rendered_rows`]).
pub fn rows_read(size: Size) -> ringaug_recompose::RowsOf {
    std::sync::Arc::new(move |cam| ViewLayout::new(cam, size).source_rows())
}

/// Recompose sample (epoch, index) of `job` and write its views, then its part (the run
/// loop's unit of work; public for the benchmark).
pub fn write_sample(
    recomposer: &Recomposer,
    job: &EpochsJob,
    epoch: u64,
    index: u64,
) -> Result<(), ExportError> {
    let sample = recomposer
        .sample(SampleKey::new(job.seed, epoch, index))
        .map_err(|source| ExportError::Sample { epoch, index, source })?;
    let dir = job.out.join(format!("images/epoch_{epoch:03}"));
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let laid = lay_out_sample(&sample, job.views.size);
    let images = write_frame(&job.out, &format!("images/epoch_{epoch:03}/{index:06}"), &laid, &job.views)?;
    let cam_instances =
        laid.cam_instances().ok_or_else(|| ExportError::Invalid("a sample without views".into()))?;
    let instances = laid.instances;
    let timestamp = recomposer
        .database()
        .frame_record(index as usize)
        .map(|(_, f)| f.timestamp_micros)
        .unwrap_or_default();
    let r = &sample.motion;
    let info = InfoSample {
        sample_idx: epoch * recomposer.len() as u64 + index,
        context_name: sample.segment.clone(),
        timestamp,
        images,
        instances,
        cam_instances,
        ringaug: SampleMeta {
            epoch: Some(epoch),
            index,
            frame: sample.frame,
            empty: sample.empty,
            rig: r.components(),
        },
        clip: None,
    };
    let part = part_path(&job.out, epoch, index, false);
    if let Some(d) = part.parent() {
        std::fs::create_dir_all(d).map_err(io(d))?;
    }
    write_json(&part, &info)
}

/// Recompose clip (epoch, clip) of `job` and write its frames' views, then its part: the
/// frames' entries in time order, with their clip keys, ego poses, instance ids, tracks and
/// velocities.
pub fn write_clip(
    recomposer: &Recomposer,
    job: &EpochsJob,
    epoch: u64,
    clip: u64,
) -> Result<(), ExportError> {
    let c = recomposer.clip(ClipKey::new(job.seed, epoch, clip)).map_err(|source| ExportError::Clip {
        epoch,
        clip,
        source,
    })?;
    let dir = job.out.join(format!("images/epoch_{epoch:03}"));
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    let ids = instance_ids(&c);
    let len = c.frames.len();
    let token = |k: usize| format!("{}-f{k:02}", scene_token(epoch, clip));
    let frames_per_epoch = recomposer.config().clip.len as u64 * recomposer.clip_frames().len() as u64;
    let mut infos = Vec::with_capacity(len);
    for (k, f) in c.frames.iter().enumerate() {
        let laid = lay_out_sample(&f.sample, job.views.size);
        let stem = format!("images/epoch_{epoch:03}/clip_{clip:06}_{k:02}");
        let images = write_frame(&job.out, &stem, &laid, &job.views)?;
        let cam_instances =
            laid.cam_instances().ok_or_else(|| ExportError::Invalid("a clip frame without views".into()))?;
        let mut instances = laid.instances;
        label_clip_instances(&mut instances, &laid.label_of_instance, &f.sample, &ids);
        let r = &c.motion;
        infos.push(InfoSample {
            sample_idx: epoch * frames_per_epoch + clip * len as u64 + k as u64,
            context_name: f.sample.segment.clone(),
            timestamp: f.timestamp_micros,
            images,
            instances,
            cam_instances,
            ringaug: SampleMeta {
                epoch: Some(epoch),
                index: f.index as u64,
                frame: f.sample.frame,
                empty: f.sample.empty,
                rig: r.components(),
            },
            clip: Some(ClipInfo {
                token: token(k),
                prev: if k > 0 { token(k - 1) } else { String::new() },
                next: if k + 1 < len { token(k + 1) } else { String::new() },
                scene_token: scene_token(epoch, clip),
                frame_idx: k,
                clip_len: len,
                ego2global: ego2global(f, &c.motion),
            }),
        });
    }
    write_json(&part_path(&job.out, epoch, clip, true), &infos)
}

/// The token of clip `clip` of `epoch` (`scene_token` in the infos; its frames' tokens add
/// `-f<KK>`).
pub fn scene_token(epoch: u64, clip: u64) -> String {
    format!("e{epoch:03}-c{clip:06}")
}

/// The instance ids of a clip: its tracks (every frame's), sorted, numbered 0, 1, ….
pub fn instance_ids(c: &Clip) -> BTreeMap<String, u64> {
    let mut t: Vec<&str> =
        c.frames.iter().flat_map(|f| f.sample.objects.iter().filter_map(|o| o.track.as_deref())).collect();
    t.sort_unstable();
    t.dedup();
    t.into_iter().map(str::to_string).zip(0..).collect()
}

/// Give a clip frame's instances their track, instance id (`ids`: [`instance_ids`]) and velocity
/// (null components where unknown); `label_of_instance` maps them to the frame's objects.
pub fn label_clip_instances(
    instances: &mut [Instance],
    label_of_instance: &[usize],
    sample: &Sample,
    ids: &BTreeMap<String, u64>,
) {
    for (inst, &label) in instances.iter_mut().zip(label_of_instance) {
        let o = &sample.objects[label];
        inst.track_id = o.track.clone();
        inst.instance_id = o.track.as_ref().and_then(|t| ids.get(t).copied());
        inst.velocity = Some(o.velocity.map_or([None, None], |[x, y]| [Some(x), Some(y)]));
    }
}

/// A clip frame's `ego2global`, 4×4: its pose times the rig motion (the ego frame is the moved
/// rig's).
pub fn ego2global(f: &ClipFrame, motion: &RigMotion) -> [[f64; 4]; 4] {
    f.global_from_vehicle.then_from(&motion.vehicle_from_moved()).to_rows()
}

/// Which labels of a frame become its instances.
pub(crate) enum Keep<'a> {
    /// Those that some written view shows: a pixel of theirs (ids are only on observed pixels),
    /// or their centre inside the view on a pixel some camera observed.
    Shown,
    /// Those flagged.
    Flagged(&'a [bool]),
}

/// A frame at the output size: its five views and its instances.
#[derive(Clone, Debug)]
pub struct LaidFrame {
    /// The views, in Waymo's (= mmdet3d's) camera order.
    pub views: Vec<CameraRgbd>,
    /// The kept labels of a class of mmdet3d's Waymo set, in the caller's order.
    pub instances: Vec<Instance>,
    /// For each instance, the index of its label in the caller's list.
    pub label_of_instance: Vec<usize>,
    /// Per view, the instances some pixel of it shows, in its camera's frame.
    pub cam_instances: Vec<Vec<CamInstance>>,
}

impl LaidFrame {
    /// The views' instances keyed by camera (the info file's `cam_instances`).
    pub fn cam_instances(&self) -> Option<CameraMap<Vec<CamInstance>>> {
        CameraMap::from_views(
            self.views.iter().map(|v| v.name).zip(self.cam_instances.iter().cloned()).collect(),
        )
    }
}

/// Lay out a frame's five views at `size` and choose its instances by `keep`; the ids layers
/// are renumbered to the instances.
pub(crate) fn lay_out_frame(
    sources: &[CameraRgbd],
    labels: &[(ringaug_core::ObjectClass, Box3, bool)],
    keep: Keep<'_>,
    size: Size,
) -> LaidFrame {
    let layouts: Vec<ViewLayout> = sources.iter().map(|s| ViewLayout::new(&s.cam, size)).collect();
    // Pixels per label in the written views.
    let mut px = vec![0usize; labels.len() + 1];
    for (s, l) in sources.iter().zip(&layouts) {
        for k in l.nearest(&s.ids, 0) {
            if let Some(p) = px.get_mut(usize::from(k)) {
                *p += 1;
            }
        }
    }
    let mut renumber = vec![0u16; labels.len() + 1];
    let (mut instances, mut label_of_instance) = (Vec::new(), Vec::new());
    for (k, (class, b, inserted)) in labels.iter().enumerate() {
        let kept = match keep {
            Keep::Shown => {
                px[k + 1] > 0 || sources.iter().zip(&layouts).any(|(s, l)| centre_observed(s, l, b))
            }
            Keep::Flagged(f) => f.get(k).copied().unwrap_or(false),
        };
        if !kept {
            continue;
        }
        if let Some(inst) = Instance::new(*class, b, *inserted) {
            instances.push(inst);
            label_of_instance.push(k);
            renumber[k + 1] = u16::try_from(instances.len()).unwrap_or(u16::MAX);
        }
    }
    let views: Vec<CameraRgbd> =
        sources.iter().zip(&layouts).map(|(s, l)| lay_out_view(s, l, &renumber)).collect();
    let cam_instances = views
        .iter()
        .map(|v| {
            let mut shown = vec![false; instances.len() + 1];
            for &id in &v.ids {
                if let Some(s) = shown.get_mut(usize::from(id)) {
                    *s = true;
                }
            }
            (0..instances.len())
                .filter(|j| shown[j + 1])
                .filter_map(|j| CamInstance::new(&instances[j], &labels[label_of_instance[j]].1, &v.cam))
                .collect()
        })
        .collect();
    LaidFrame { views, instances, label_of_instance, cam_instances }
}

/// Whether the centre of `b` lies inside the written view `l` of `s` on an observed pixel.
fn centre_observed(s: &CameraRgbd, l: &ViewLayout, b: &Box3) -> bool {
    let (w, h) = (s.cam.width_px as usize, s.cam.height_px as usize);
    let inside = l.camera.project(b.center).is_some_and(|p| l.camera.contains(p));
    inside
        && s.cam.project(b.center).is_some_and(|p| {
            let (c, r) = (p.u.floor(), p.v.floor());
            c >= 0.0
                && r >= 0.0
                && (c as usize) < w
                && (r as usize) < h
                && s.observed[r as usize * w + c as usize]
        })
}

/// Lay out a recomposed sample as `ringaug epochs` writes it (the instances: the labels some
/// written view shows).
pub fn lay_out_sample(sample: &Sample, size: Size) -> LaidFrame {
    let labels: Vec<(ringaug_core::ObjectClass, Box3, bool)> =
        sample.objects.iter().map(|o: &SampleObject| (o.class, o.box3, o.inserted)).collect();
    lay_out_frame(&sample.cameras, &labels, Keep::Shown, size)
}

/// Write a laid-out frame's views; their info entries.
pub(crate) fn write_frame(
    root: &Path,
    stem: &str,
    frame: &LaidFrame,
    opts: &ViewOptions,
) -> Result<Images, ExportError> {
    let views = frame
        .views
        .iter()
        .map(|v| Ok((v.name, write_view(root, stem, v, opts)?)))
        .collect::<Result<Vec<_>, ExportError>>()?;
    Images::from_views(views).ok_or_else(|| ExportError::Invalid(format!("{stem}: no camera, or one twice")))
}

/// Read every part in each epoch's order and write `infos/epoch_EEE.json` and
/// `infos/all_epochs.json` (epoch-major), then the manifest with the shards' status.
fn assemble(out: &Path, mut manifest: EpochsManifest) -> Result<InfosSummary, ExportError> {
    let id = manifest.identity.clone();
    let meta = MetaInfo::new(serde_json::to_value(&id).map_err(|e| ExportError::Invalid(e.to_string()))?);
    let n = units_per_epoch(&id);
    let mut all = Vec::new();
    let mut summary = InfosSummary { samples_per_epoch: Vec::new(), dropped_without_labels: 0, instances: 0 };
    for e in 0..id.epochs {
        let mut order: Vec<u64> = (0..n).collect();
        order.shuffle(&mut SampleKey::new(id.seed, e, 0).block_rng(Stream::Order, u64::MAX));
        let mut list = Vec::with_capacity(order.len());
        for i in order {
            let path = part_of(out, &id, e, i);
            if id.clip_len.is_some() {
                // A clip's frames stay together and in order, labelled or not.
                let frames: Vec<InfoSample> = read_json(&path)?;
                summary.instances += frames.iter().map(|s| s.instances.len()).sum::<usize>();
                list.extend(frames);
                continue;
            }
            let s: InfoSample = read_json(&path)?;
            if s.instances.is_empty() {
                summary.dropped_without_labels += 1;
                continue;
            }
            summary.instances += s.instances.len();
            list.push(s);
        }
        summary.samples_per_epoch.push(list.len());
        let file = InfoFile { metainfo: meta.clone(), data_list: list };
        write_json(&out.join(format!("infos/epoch_{e:03}.json")), &file)?;
        all.extend(file.data_list);
    }
    write_json(&out.join("infos/all_epochs.json"), &InfoFile { metainfo: meta, data_list: all })?;
    manifest.shards = read_shards(out)?;
    manifest.infos = Some(summary.clone());
    write_json(&manifest_path(out), &manifest)?;
    Ok(summary)
}

fn read_shards(out: &Path) -> Result<BTreeMap<String, ShardStatus>, ExportError> {
    let dir = out.join("shards");
    let mut shards = BTreeMap::new();
    let Ok(entries) = std::fs::read_dir(&dir) else { return Ok(shards) };
    for e in entries {
        let e = e.map_err(io(&dir))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if let Some(stem) = name.strip_suffix(".json").filter(|s| !s.starts_with('.')) {
            shards.insert(stem.replace("-of-", "/"), read_json(&e.path())?);
        }
    }
    Ok(shards)
}

/// Temporaries of this host's killed runs under `out` ([`ringaug_core::remove_stale_temporaries`]).
fn remove_stale_temporaries(out: &Path) -> Result<(), ExportError> {
    ringaug_core::remove_stale_temporaries(out).map(|_| ()).map_err(io(out))
}

/// Run `f` holding the folder's lock (`epochs.lock`, advisory): shards that finish at once
/// assemble one after the other.
fn locked<T>(out: &Path, f: impl FnOnce() -> Result<T, ExportError>) -> Result<T, ExportError> {
    let path = out.join("epochs.lock");
    let lock = ringaug_core::lock_file(&path).map_err(io(&path))?;
    let r = f();
    drop(lock);
    r
}

/// FNV-1a 64 over the database's index files (names and bytes, sorted by name).
pub fn database_identity(root: &Path) -> Result<String, ExportError> {
    let mut files = vec![root.join("db.json")];
    for sub in ["scenes", "objects"] {
        let dir = root.join(sub);
        let Ok(entries) = std::fs::read_dir(&dir) else { continue };
        for e in entries {
            let p = e.map_err(io(&dir))?.path();
            if p.extension().is_some_and(|x| x == "json") {
                files.push(p);
            }
        }
    }
    files.sort();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for b in bytes {
            h = (h ^ u64::from(*b)).wrapping_mul(0x0100_0000_01b3);
        }
    };
    for f in &files {
        let rel = f.strip_prefix(root).unwrap_or(f).to_string_lossy().into_owned();
        eat(rel.as_bytes());
        eat(&std::fs::read(f).map_err(io(f))?);
    }
    Ok(format!("fnv1a64:{h:016x}"))
}

pub(crate) fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), ExportError> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(io(d))?;
    }
    let bytes = serde_json::to_vec(value)
        .map_err(|e| ExportError::Json { path: path.to_path_buf(), message: e.to_string() })?;
    write_atomic(path, &bytes).map_err(io(path))
}

pub(crate) fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, ExportError> {
    let bytes = std::fs::read(path).map_err(io(path))?;
    serde_json::from_slice(&bytes)
        .map_err(|e| ExportError::Json { path: path.to_path_buf(), message: e.to_string() })
}
