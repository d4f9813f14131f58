//! `ringaug._native`: the recomposed ring samples of `ringaug-recompose`, laid out as
//! `ringaug epochs` writes them, returned as numpy arrays (the design: docs/dataloader.md).
//!
//! * Every heavy call releases the GIL and runs inside one process-local rayon pool
//!   ([`pool::with_pool`]), rebuilt after a fork (the pid changed) and dropped before one
//!   (`_quiesce`, registered with `os.register_at_fork` by the Python package); nothing uses
//!   rayon's global pool, which hangs in a forked child.
//! * A sample is a function of (database, settings, seed, epoch, index) only: no output depends
//!   on the thread count, the worker or the process.
//! * Errors are Python exceptions with the Rust message (`ValueError` for bad arguments and
//!   settings, `IndexError` for an index out of range, `OSError` for a missing database).

mod pool;
mod settings;

use numpy::ndarray::{Array1, Array2, Array3, Array4};
use numpy::{IntoPyArray, PyReadwriteArray4, PyUntypedArrayMethods};
use pyo3::exceptions::{PyIndexError, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use ringaug_export::Size;
use ringaug_export::epochs::{
    LaidFrame, ego2global, instance_ids, label_clip_instances, lay_out_sample, scene_token,
};
use ringaug_export::infos::InfoCamera;
use ringaug_recompose::{ClipKey, Database, RecomposeError, Recomposer, Sample, SampleKey};
use std::path::PathBuf;

/// One recomposed sample, laid out, ready to become arrays.
struct Laid {
    sample: Sample,
    frame: LaidFrame,
    timestamp: i64,
}

/// The constructor's arguments (db, config, num_threads, size, clip_len), for pickling.
type NewArgs = (PathBuf, Option<PathBuf>, Option<usize>, String, Option<usize>);

/// Recomposed ring samples of a database.
#[pyclass(module = "ringaug._native", frozen)]
struct Augmenter {
    db: PathBuf,
    config: Option<PathBuf>,
    num_threads: Option<usize>,
    size: Size,
    clip_len: Option<usize>,
    recomposer: Recomposer,
    /// The cameras of every sample, in order (`[recompose] cameras`, or the database's).
    cameras: Vec<String>,
}

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn recompose_error(e: RecomposeError) -> PyErr {
    match e {
        RecomposeError::IndexOutOfRange { .. } | RecomposeError::ClipOutOfRange { .. } => {
            PyIndexError::new_err(e.to_string())
        }
        RecomposeError::NotADatabase { .. } => PyOSError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

impl Augmenter {
    /// A laid-out sample's dict ([`to_dict`]) with its images `img` as an (N, H, W, 3) array.
    fn dict_with_img<'py>(
        &self,
        py: Python<'py>,
        laid: &Laid,
        img: Vec<u8>,
        depth: bool,
        observed: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let d = to_dict(py, laid, depth, observed)?;
        let (h, w) = (self.size.height_px as usize, self.size.width_px as usize);
        let img = Array4::from_shape_vec((laid.frame.views.len(), h, w, 3), img).map_err(value_error)?;
        d.set_item("img", img.into_pyarray(py))?;
        Ok(d)
    }

    fn laid(
        &self,
        index: u64,
        epoch: u64,
        seed: u64,
        num_threads: Option<usize>,
    ) -> Result<Laid, RecomposeError> {
        let threads = pool::resolve_threads(num_threads.or(self.num_threads));
        pool::with_pool(threads, || {
            let sample = self.recomposer.sample(SampleKey::new(seed, epoch, index))?;
            let frame = lay_out_sample(&sample, self.size);
            let timestamp = self
                .recomposer
                .database()
                .frame_record(index as usize)
                .map(|(_, f)| f.timestamp_micros)
                .unwrap_or_default();
            Ok(Laid { sample, frame, timestamp })
        })
    }
}

#[pymethods]
impl Augmenter {
    /// Open database `db` with settings `config` (a TOML file overriding the defaults, as
    /// `ringaug --config`); `num_threads` (default: see `set_num_threads`); `size` "HxW" of
    /// every view (default: `[export] size`).
    #[new]
    #[pyo3(signature = (db, config=None, num_threads=None, size=None, clip_len=None))]
    fn new(
        db: PathBuf,
        config: Option<PathBuf>,
        num_threads: Option<usize>,
        size: Option<String>,
        clip_len: Option<usize>,
    ) -> PyResult<Self> {
        if num_threads == Some(0) {
            return Err(value_error("num_threads must be at least 1"));
        }
        let mut resolved = settings::resolve(config.as_deref()).map_err(value_error)?;
        if let Some(len) = clip_len {
            resolved.recompose.clip.len = len;
        }
        let size: Size = size.as_deref().unwrap_or(&resolved.size).parse().map_err(value_error)?;
        let database = Database::open(&db).map_err(recompose_error)?;
        // In the order the samples hold them (the database's), whatever the settings' order.
        let cameras: Vec<String> = database
            .rig(0, resolved.recompose.camera_subset())
            .map_err(recompose_error)?
            .names()
            .into_iter()
            .map(|n| n.as_str().to_string())
            .collect();
        // Its views read these rows alone, as `ringaug epochs --size` does.
        let recomposer = Recomposer::new(database, resolved.recompose)
            .map_err(recompose_error)?
            .with_rendered_rows(ringaug_export::rows_read(size));
        Ok(Self { db, config, num_threads, size, clip_len, recomposer, cameras })
    }

    /// Samples per epoch (the scene database's frames).
    fn __len__(&self) -> usize {
        self.recomposer.len()
    }

    /// (height, width) of every view.
    #[getter]
    fn size(&self) -> (u32, u32) {
        (self.size.height_px, self.size.width_px)
    }

    /// The cameras of every sample, in order: the first axis of `img`, `cam2img`, … (the five
    /// of the ring, or `[recompose] cameras`, e.g. `["FRONT"]`).
    #[getter]
    fn cameras(&self) -> Vec<String> {
        self.cameras.clone()
    }

    /// (context_name, timestamp) of every index: the frame key of mmdet3d's infos.
    fn keys(&self) -> Vec<(String, i64)> {
        let db = self.recomposer.database();
        (0..db.frames().len())
            .filter_map(|i| db.frame_record(i).map(|(seg, f)| (seg.name.clone(), f.timestamp_micros)))
            .collect()
    }

    /// The database folder.
    #[getter]
    fn db(&self) -> PathBuf {
        self.db.clone()
    }

    /// Pickles by path: the database is opened again where it is unpickled.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, NewArgs)> {
        let me = slf.get();
        Ok((
            slf.get_type().into_any(),
            (me.db.clone(), me.config.clone(), me.num_threads, me.size.to_string(), me.clip_len),
        ))
    }

    /// The sample of (seed, epoch, index) as `ringaug epochs` lays it out (before JPEG
    /// encoding): a dict of numpy arrays and the per-object provenance.
    #[pyo3(signature = (index, epoch=0, seed=0, *, bgr=false, depth=false, observed=false, num_threads=None))]
    #[allow(clippy::too_many_arguments)]
    fn sample<'py>(
        &self,
        py: Python<'py>,
        index: u64,
        epoch: u64,
        seed: u64,
        bgr: bool,
        depth: bool,
        observed: bool,
        num_threads: Option<usize>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (laid, img) = py
            .detach(|| {
                let laid = self.laid(index, epoch, seed, num_threads)?;
                let img = stack_rgb(&laid.frame, bgr);
                Ok::<_, RecomposeError>((laid, img))
            })
            .map_err(recompose_error)?;
        self.dict_with_img(py, &laid, img, depth, observed)
    }

    /// Clips per epoch: each segment's frames cut into clips of `clip_len` frames
    /// (`[recompose.clip]` `len` and `stride`).
    #[getter]
    fn num_clips(&self) -> usize {
        self.recomposer.clip_frames().len()
    }

    /// Frames per clip.
    #[getter]
    fn clip_len(&self) -> usize {
        self.recomposer.config().clip.len
    }

    /// The clip of (seed, epoch, clip), as `ringaug epochs --clip-len` lays it out: a list of its
    /// frames in time order, each a dict as `sample` gives, plus `ego2global` (4×4, global from
    /// the frame's ego frame), `frame_idx`, `scene_token`, and per instance `instance_ids` (stable
    /// over the clip), `track_ids` and `velocities` ((n, 2) m/s in the ego frame, NaN where
    /// unknown).
    #[pyo3(signature = (clip, epoch=0, seed=0, *, bgr=false, depth=false, observed=false, num_threads=None))]
    #[allow(clippy::too_many_arguments)]
    fn clip<'py>(
        &self,
        py: Python<'py>,
        clip: u64,
        epoch: u64,
        seed: u64,
        bgr: bool,
        depth: bool,
        observed: bool,
        num_threads: Option<usize>,
    ) -> PyResult<Bound<'py, PyList>> {
        let threads = pool::resolve_threads(num_threads.or(self.num_threads));
        let frames = py
            .detach(|| {
                pool::with_pool(threads, || {
                    let c = self.recomposer.clip(ClipKey::new(seed, epoch, clip))?;
                    let ids = instance_ids(&c);
                    let motion = c.motion;
                    let frames: Vec<(Laid, Vec<u8>, [[f64; 4]; 4])> = c
                        .frames
                        .into_iter()
                        .map(|f| {
                            let pose = ego2global(&f, &motion);
                            let mut frame = lay_out_sample(&f.sample, self.size);
                            label_clip_instances(
                                &mut frame.instances,
                                &frame.label_of_instance,
                                &f.sample,
                                &ids,
                            );
                            let img = stack_rgb(&frame, bgr);
                            (Laid { sample: f.sample, frame, timestamp: f.timestamp_micros }, img, pose)
                        })
                        .collect();
                    Ok::<_, RecomposeError>(frames)
                })
            })
            .map_err(recompose_error)?;
        let out = PyList::empty(py);
        for (k, (laid, img, pose)) in frames.into_iter().enumerate() {
            let d = self.dict_with_img(py, &laid, img, depth, observed)?;
            let pose: Vec<f64> = pose.iter().flatten().copied().collect();
            d.set_item(
                "ego2global",
                Array2::from_shape_vec((4, 4), pose).map_err(value_error)?.into_pyarray(py),
            )?;
            d.set_item("frame_idx", k)?;
            d.set_item("scene_token", scene_token(epoch, clip))?;
            let inst = &laid.frame.instances;
            let ids: Vec<i64> = inst.iter().map(|i| i.instance_id.map_or(-1, |v| v as i64)).collect();
            d.set_item("instance_ids", Array1::from_vec(ids).into_pyarray(py))?;
            let tracks: Vec<String> = inst.iter().map(|i| i.track_id.clone().unwrap_or_default()).collect();
            d.set_item("track_ids", tracks)?;
            let v: Vec<f64> = inst
                .iter()
                .flat_map(|i| i.velocity.unwrap_or_default().map(|c| c.unwrap_or(f64::NAN)))
                .collect();
            d.set_item(
                "velocities",
                Array2::from_shape_vec((inst.len(), 2), v).map_err(value_error)?.into_pyarray(py),
            )?;
            out.append(d)?;
        }
        Ok(out)
    }

    /// As `sample`, with the images written into `out`, a writable C-contiguous (N, H, W, 3)
    /// uint8 array (N: `len(cameras)`) (e.g. a slot of a preallocated batch); the dict holds everything else.
    #[pyo3(signature = (out, index, epoch=0, seed=0, *, bgr=false, depth=false, observed=false, num_threads=None))]
    #[allow(clippy::too_many_arguments)]
    fn sample_into<'py>(
        &self,
        py: Python<'py>,
        mut out: PyReadwriteArray4<'py, u8>,
        index: u64,
        epoch: u64,
        seed: u64,
        bgr: bool,
        depth: bool,
        observed: bool,
        num_threads: Option<usize>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (h, w) = (self.size.height_px as usize, self.size.width_px as usize);
        let n = self.cameras.len();
        if out.shape() != [n, h, w, 3] {
            return Err(value_error(format!("out has shape {:?}, expected ({n}, {h}, {w}, 3)", out.shape())));
        }
        let slice = out.as_slice_mut().map_err(|_| value_error("out must be C-contiguous and writable"))?;
        let laid = py
            .detach(|| {
                let laid = self.laid(index, epoch, seed, num_threads)?;
                if laid.frame.views.len() == n {
                    fill_rgb(&laid.frame, bgr, slice);
                }
                Ok::<_, RecomposeError>(laid)
            })
            .map_err(recompose_error)?;
        if laid.frame.views.len() != n {
            return Err(value_error(format!(
                "sample {index} has {} views, not the {n} of `cameras` (a database frame without some camera)",
                laid.frame.views.len()
            )));
        }
        to_dict(py, &laid, depth, observed)
    }
}

/// The views' RGB as one (N, H, W, 3) buffer.
fn stack_rgb(frame: &LaidFrame, bgr: bool) -> Vec<u8> {
    let n: usize = frame.views.iter().map(|v| v.rgb.len()).sum();
    let mut out = vec![0u8; n];
    fill_rgb(frame, bgr, &mut out);
    out
}

fn fill_rgb(frame: &LaidFrame, bgr: bool, out: &mut [u8]) {
    let mut at = 0;
    for v in &frame.views {
        let dst = &mut out[at..at + v.rgb.len()];
        if bgr {
            for (d, s) in dst.chunks_exact_mut(3).zip(v.rgb.chunks_exact(3)) {
                d.copy_from_slice(&[s[2], s[1], s[0]]);
            }
        } else {
            dst.copy_from_slice(&v.rgb);
        }
        at += v.rgb.len();
    }
}

fn matrices(frame: &LaidFrame) -> [Array3<f64>; 3] {
    let infos: Vec<InfoCamera> = frame.views.iter().map(|v| InfoCamera::new(&v.cam, String::new())).collect();
    let stack = |pick: fn(&InfoCamera) -> &[[f64; 4]; 4]| {
        let flat: Vec<f64> = infos.iter().flat_map(|i| pick(i).iter().flatten().copied()).collect();
        Array3::from_shape_vec((infos.len(), 4, 4), flat).unwrap_or_else(|_| Array3::zeros((0, 4, 4)))
    };
    [stack(|i| &i.cam2img), stack(|i| &i.lidar2cam), stack(|i| &i.lidar2img)]
}

fn to_dict<'py>(py: Python<'py>, laid: &Laid, depth: bool, observed: bool) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let f = &laid.frame;
    let [cam2img, lidar2cam, lidar2img] = matrices(f);
    d.set_item("cam2img", cam2img.into_pyarray(py))?;
    d.set_item("lidar2cam", lidar2cam.into_pyarray(py))?;
    d.set_item("lidar2img", lidar2img.into_pyarray(py))?;
    let n = f.instances.len();
    let boxes: Vec<f64> = f.instances.iter().flat_map(|i| i.bbox_3d).collect();
    d.set_item("gt_bboxes_3d", Array2::from_shape_vec((n, 7), boxes).map_err(value_error)?.into_pyarray(py))?;
    let labels: Vec<i64> = f.instances.iter().map(|i| i.bbox_label_3d).collect();
    d.set_item("gt_labels_3d", Array1::from_vec(labels).into_pyarray(py))?;
    let (h, w) = f.views.first().map_or((0, 0), |v| (v.cam.height_px as usize, v.cam.width_px as usize));
    if depth {
        let z: Vec<f32> = f.views.iter().flat_map(|v| v.depth.iter().copied()).collect();
        d.set_item(
            "depth",
            Array3::from_shape_vec((f.views.len(), h, w), z).map_err(value_error)?.into_pyarray(py),
        )?;
    }
    if observed {
        let o: Vec<bool> = f.views.iter().flat_map(|v| v.observed.iter().copied()).collect();
        d.set_item(
            "observed",
            Array3::from_shape_vec((f.views.len(), h, w), o).map_err(value_error)?.into_pyarray(py),
        )?;
    }
    let s = &laid.sample;
    d.set_item("context_name", &s.segment)?;
    d.set_item("timestamp", laid.timestamp)?;
    d.set_item("frame", s.frame)?;
    d.set_item("empty", s.empty)?;
    let r = &s.motion;
    d.set_item("rig", r.components())?;
    let objects = PyList::empty(py);
    for &k in &f.label_of_instance {
        let o = &s.objects[k];
        let od = PyDict::new(py);
        od.set_item("class", o.class.as_str())?;
        od.set_item("inserted", o.inserted)?;
        od.set_item("visible", o.visible)?;
        match &o.source {
            Some(src) => {
                let sd = PyDict::new(py);
                sd.set_item("segment", &src.segment)?;
                sd.set_item("frame", src.frame)?;
                sd.set_item("track_id", &src.track_id)?;
                od.set_item("source", sd)?;
            }
            None => od.set_item("source", py.None())?,
        }
        objects.append(od)?;
    }
    d.set_item("objects", objects)?;
    Ok(d)
}

/// Threads of every later call without an explicit `num_threads` (None: back to the default:
/// `RINGAUG_NUM_THREADS`, else 1 in a forked child, else all cores).
#[pyfunction]
#[pyo3(signature = (n=None))]
fn set_num_threads(n: Option<usize>) -> PyResult<()> {
    if n == Some(0) {
        return Err(value_error("set_num_threads: n must be at least 1"));
    }
    pool::set_default_threads(n);
    Ok(())
}

/// The thread count a call without `num_threads` would use now.
#[pyfunction]
fn get_num_threads() -> usize {
    pool::resolve_threads(None)
}

/// Drop the process-local pool and join its threads (before a fork; rebuilt on next use).
#[pyfunction]
fn _quiesce(py: Python<'_>) {
    py.detach(pool::quiesce);
}

/// Test hook: start rayon's global pool (which a forked child must never use).
#[pyfunction]
fn _touch_global_pool(py: Python<'_>) -> usize {
    py.detach(pool::touch_global_pool)
}

/// The module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    pool::note_module_pid();
    m.add_class::<Augmenter>()?;
    m.add_function(wrap_pyfunction!(set_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(get_num_threads, m)?)?;
    m.add_function(wrap_pyfunction!(_quiesce, m)?)?;
    m.add_function(wrap_pyfunction!(_touch_global_pool, m)?)?;
    Ok(())
}
