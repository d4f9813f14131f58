//! The bodies of ringaug's fuzz targets, one function per target.
//!
//! `cargo +nightly fuzz run <target>` drives them with libFuzzer (`fuzz_targets/*.rs` are one
//! line each); the workspace compiles this same file into `tests/fuzz_replay.rs`, which replays
//! every committed corpus file and every crash found so far on the stable toolchain. A body
//! returns normally on any input: errors are expected, a panic, an abort, a hang or an
//! allocation beyond libFuzzer's `-rss_limit_mb` is the bug.
//!
//! What each one reaches:
//! - [`tfrecord`]: TFRecord framing (lengths, both CRCs, resynchronisation after corruption).
//! - [`frame`]: a `Frame` payload → `RingFrame`, its LiDAR points, its summary, its camera
//!   JPEG headers and panoptic PNGs.
//! - [`range_image`]: one LiDAR return's range image, camera projections and pose image
//!   (serialized `MatrixFloat`/`MatrixInt32`, zlib-compressed here as Waymo stores them) against
//!   a real calibration.
//! - [`eval_json`]: `ringaug eval`'s inputs (ground truth, predictions, rig file) and the metric
//!   itself on whatever parses.
//! - [`db`]: a database whose `db.json`, scene index, object index or one pack blob is the input,
//!   opened and read the way `ringaug sample` reads it.
//! - [`settings`]: a `--config` TOML file merged over `configs/default.toml`, deserialized and
//!   validated section by section.
//! - [`v2`]: a Waymo v2 root whose component file is the input (a Parquet file, its footer,
//!   pages, schema and values), joined into ring frames.

#![allow(missing_docs)]

use ringaug_decode::{ReaderOptions, RecordReader, RingFrame, proto};
use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Records read from one input at most (bounds the time of one execution).
const MAX_RECORDS: usize = 256;

/// TFRecord framing, strict and with `skip_corrupt`.
pub fn tfrecord(data: &[u8]) {
    for skip_corrupt in [false, true] {
        let options = ReaderOptions { max_record_bytes: 1 << 20, skip_corrupt };
        let reader = RecordReader::new(Cursor::new(data), Path::new("fuzz.tfrecord"), options);
        for record in reader.take(MAX_RECORDS) {
            if let Err(e) = record {
                let _ = e.to_string();
            }
        }
    }
}

/// A `Frame` payload, decoded as `ringaug inspect` and `ringaug build` decode it.
pub fn frame(data: &[u8]) {
    let Ok(frame) = RingFrame::decode(data) else { return };
    exercise_frame(&frame);
}

fn exercise_frame(frame: &RingFrame) {
    let _ = ringaug_decode::point_cloud(frame);
    let _ = ringaug_decode::FrameSummary::of(frame).map(|s| s.to_text());
    for view in frame.cameras.values() {
        let _ = ringaug_decode::jpeg::dimensions(&view.jpeg);
        if let Some(p) = &view.panoptic {
            let _ = ringaug_decompose::build::decode_panoptic(&p.png);
        }
    }
}

/// A synthetic frame (LiDAR included) at a small camera scale: the calibration that
/// [`range_image`] decodes against, and the seeds' source.
pub fn synthetic_frame() -> &'static proto::Frame {
    static FRAME: OnceLock<proto::Frame> = OnceLock::new();
    FRAME.get_or_init(|| {
        let cfg =
            ringaug_synth::SynthConfig { frames: 1, scale: 0.05, write_truth: false, ..Default::default() };
        let rig = ringaug_synth::SensorRig::waymo_sample(cfg.scale).expect("synthetic rig");
        let world = ringaug_synth::World::generate(cfg.seed, 0.1);
        let sim = ringaug_synth::simulate_frame(&world, &rig, &cfg, 0).expect("synthetic frame");
        ringaug_synth::frame_proto(&world, &rig, &cfg, &sim).expect("synthetic frame proto")
    })
}

fn synthetic_ring() -> &'static RingFrame {
    static RING: OnceLock<RingFrame> = OnceLock::new();
    RING.get_or_init(|| RingFrame::from_proto(synthetic_frame().clone()).expect("synthetic frame decodes"))
}

/// Splits `data` into the three matrices of one return: `[len_a u16][len_b u16][a][b][c]`.
pub fn split_return(data: &[u8]) -> Option<[&[u8]; 3]> {
    let len_a = usize::from(u16::from_le_bytes([*data.first()?, *data.get(1)?]));
    let len_b = usize::from(u16::from_le_bytes([*data.get(2)?, *data.get(3)?]));
    let rest = &data[4..];
    let a = &rest[..len_a.min(rest.len())];
    let rest = &rest[a.len()..];
    let b = &rest[..len_b.min(rest.len())];
    Some([a, b, &rest[b.len()..]])
}

/// The inverse of [`split_return`] (for seeds).
pub fn join_return(a: &[u8], b: &[u8], c: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(4 + a.len() + b.len() + c.len());
    out.extend_from_slice(&u16::try_from(a.len()).unwrap_or(u16::MAX).to_le_bytes());
    out.extend_from_slice(&u16::try_from(b.len()).unwrap_or(u16::MAX).to_le_bytes());
    out.extend_from_slice(a);
    out.extend_from_slice(b);
    out.extend_from_slice(c);
    out
}

fn zlib(bytes: &[u8]) -> Vec<u8> {
    use std::io::Write as _;
    let mut e = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::fast());
    e.write_all(bytes).expect("in-memory zlib");
    e.finish().expect("in-memory zlib")
}

/// One return of the TOP LiDAR: range image, camera projections (empty: none), pose image
/// (empty: none), each a serialized matrix.
pub fn range_image(data: &[u8]) {
    let Some([a, b, c]) = split_return(data) else { return };
    let ring = synthetic_ring();
    let Some(calibration) = ring.lidar_calibrations.get(&ringaug_decode::LaserName::Top) else { return };
    let ri = proto::RangeImage {
        range_image_compressed: Some(zlib(a)),
        camera_projection_compressed: (!b.is_empty()).then(|| zlib(b)),
        ..Default::default()
    };
    let Some(ri) = ringaug_decode::lidar::ReturnImages::from_proto(ri) else { return };
    let pose = if c.is_empty() {
        None
    } else {
        match ringaug_decode::lidar::decompress_matrix_float(&zlib(c), 6) {
            Ok(m) => Some(m),
            Err(_) => return,
        }
    };
    let vehicle_from_global = ring.global_from_vehicle.inverse();
    let mut out = Vec::new();
    for return_index in [0, 1] {
        out.clear();
        let _ = ringaug_decode::lidar::decode_return(
            calibration,
            &ri,
            pose.as_ref(),
            &vehicle_from_global,
            return_index,
            &mut out,
        );
    }
}

/// `[ground truth] 0x00 [predictions] 0x00 [rig]`, each part optional.
pub fn eval_json(data: &[u8]) {
    use ringaug_eval::{BoxKind, EvalConfig, parse_str};
    let mut parts = data.splitn(3, |b| *b == 0).map(std::str::from_utf8);
    let (Some(Ok(gt)), pred, rig) = (parts.next(), parts.next(), parts.next()) else { return };
    let rig = rig.and_then(Result::ok).map(ringaug_eval::AzimuthFov::from_json_str);
    let Ok(gt) = parse_str(gt, "gt.json", BoxKind::GroundTruth) else { return };
    let Some(Ok(pred)) = pred.map(|p| p.map(|p| parse_str(p, "pred.json", BoxKind::Prediction))) else {
        return;
    };
    let Ok(pred) = pred else { return };
    if gt.num_boxes() + pred.num_boxes() > 4000 {
        return;
    }
    let mut cfg = EvalConfig::default();
    let _ = ringaug_eval::evaluate(&gt, &pred, &cfg);
    if let Some(Ok(rig)) = rig {
        cfg.visibility = Some(std::sync::Arc::new(rig));
        cfg.min_num_pts = None;
        let _ = ringaug_eval::evaluate(&gt, &pred, &cfg);
    }
}

/// A v2 dataset root whose `camera_calibration`, `camera_image`, `lidar_box`,
/// `lidar_calibration`, `stats` or `vehicle_pose` file (the selector byte, in that order) is the
/// input, read into ring frames as `ringaug build` and `inspect` read a v2 root.
pub fn v2(data: &[u8]) {
    let Some((&selector, rest)) = data.split_first() else { return };
    let t = template_v2();
    let (path, original) = &t.files[usize::from(selector) % t.files.len()];
    if std::fs::write(path, rest).is_ok()
        && let Ok(frames) = ringaug_decode_v2::Dataset::open(&t.root).and_then(|d| d.frames(&t.segment))
    {
        for frame in frames.take(4).flatten() {
            exercise_frame(&frame);
        }
    }
    std::fs::write(path, original).expect("restoring the template v2 root");
}

/// Build the template v2 root once, before fuzzing starts.
pub fn warm_up_v2() {
    let _ = template_v2();
}

/// A one-frame synthetic v2 root (no LiDAR returns, which the `range_image` target covers) and
/// the pristine bytes of its files, sorted by path.
struct TemplateV2 {
    _dir: tempfile::TempDir,
    root: PathBuf,
    segment: String,
    files: Vec<(PathBuf, Vec<u8>)>,
}

fn template_v2() -> &'static TemplateV2 {
    static T: OnceLock<TemplateV2> = OnceLock::new();
    T.get_or_init(|| {
        let dir = tempfile::tempdir().expect("temporary folder");
        let root = dir.path().join("v2");
        let mut frame = synthetic_frame().clone();
        frame.lasers.clear();
        let segment = frame.context.as_ref().and_then(|c| c.name.clone()).expect("synthetic segment name");
        let mut w = ringaug_decode_v2::SegmentWriter::create(&root, &segment).expect("template v2 root");
        w.push(&frame).expect("template v2 frame");
        let mut paths = w.finish().expect("template v2 files");
        paths.sort();
        let files = paths
            .into_iter()
            .map(|p| {
                let bytes = std::fs::read(&p).expect("template file");
                (p, bytes)
            })
            .collect();
        TemplateV2 { _dir: dir, root, segment, files }
    })
}

/// A built one-frame synthetic database, its working copy, and the pristine bytes of its files.
struct TemplateDb {
    _dir: tempfile::TempDir,
    work: PathBuf,
    files: Vec<(PathBuf, Vec<u8>)>,
}

fn template_db() -> &'static TemplateDb {
    static DB: OnceLock<TemplateDb> = OnceLock::new();
    DB.get_or_init(|| {
        let dir = tempfile::tempdir().expect("temporary folder");
        let seg = dir.path().join("seg");
        let cfg =
            ringaug_synth::SynthConfig { frames: 1, scale: 0.1, write_truth: false, ..Default::default() };
        let out = ringaug_synth::generate_segment(&seg, &cfg).expect("synthetic segment");
        let work = dir.path().join("db");
        let stages = default_stages();
        let entry = ringaug_decompose::build_segment(
            &out.tfrecord,
            &work,
            &stages,
            false,
            &ringaug_decompose::build::NoProgress,
        )
        .expect("template database");
        let files = db_files(&work, &entry.segment)
            .into_iter()
            .map(|p| {
                let bytes = std::fs::read(&p).expect("template file");
                (p, bytes)
            })
            .collect();
        TemplateDb { _dir: dir, work, files }
    })
}

/// `db.json`, the scene index, the object index, the scene pack, the object pack.
fn db_files(db: &Path, segment: &str) -> Vec<PathBuf> {
    vec![
        db.join("db.json"),
        db.join("scenes").join(format!("{segment}.json")),
        db.join("objects").join(format!("{segment}.json")),
        db.join("scenes").join(format!("{segment}.pack")),
        db.join("objects").join(format!("{segment}.pack")),
    ]
}

/// The settings sections of `configs/default.toml` that the library stages read.
fn default_stages() -> ringaug_decompose::Stages {
    let l = ringaug_core::settings::resolve_text("(defaults)", None).expect("configs/default.toml");
    ringaug_decompose::Stages {
        build: l.section("build").expect("[build]"),
        ground: l.section("ground").expect("[ground]"),
        freespace: l.section("freespace").expect("[freespace]"),
    }
}

/// Calls `f` on every blob the two indexes name, in index order (scenes first), with the object
/// it belongs to (`None`: a scene's).
fn for_each_blob(
    scenes: &mut ringaug_db::records::SceneIndex,
    objects: &mut ringaug_db::records::ObjectIndex,
    mut f: impl FnMut(Option<usize>, &mut ringaug_db::Blob),
) {
    for frame in &mut scenes.frames {
        frame.freespace.iter_mut().for_each(|b| f(None, b));
        for c in &mut frame.cameras {
            [&mut c.rgb, &mut c.depth, &mut c.mask].into_iter().for_each(|b| f(None, b));
            if let Some(p) = &mut c.empty {
                [&mut p.rgb, &mut p.depth].into_iter().for_each(|b| f(None, b));
            }
        }
    }
    for (i, o) in objects.objects.iter_mut().enumerate() {
        [&mut o.points, &mut o.colours, &mut o.footprints, &mut o.pixels]
            .into_iter()
            .for_each(|b| f(Some(i), b));
    }
}

/// Every blob of the two indexes with its owner, in [`for_each_blob`]'s order.
pub fn db_blobs(
    scenes: &ringaug_db::records::SceneIndex,
    objects: &ringaug_db::records::ObjectIndex,
) -> Vec<(Option<usize>, ringaug_db::Blob)> {
    let mut out = Vec::new();
    for_each_blob(&mut scenes.clone(), &mut objects.clone(), |owner, b| out.push((owner, b.clone())));
    out
}

/// Input `[selector][bytes]`: selector % 4 = 0 `db.json`, 1 scene index, 2 object index are
/// replaced by `bytes`; 3: `bytes[0]` picks a blob whose content becomes `bytes[1..]` (appended
/// to its pack, the index pointing at it with a matching CRC, so the decoders see it).
pub fn db(data: &[u8]) {
    let Some((&selector, rest)) = data.split_first() else { return };
    let t = template_db();
    let written = match selector % 4 {
        k @ 0..=2 => write_file(&t.files[usize::from(k)].0, rest).map(|()| None),
        _ => replace_blob(t, rest),
    };
    if let Some(object) = written {
        read_db(&t.work, object);
    }
    for (path, bytes) in &t.files {
        std::fs::write(path, bytes).expect("restoring the template database");
    }
}

fn write_file(path: &Path, bytes: &[u8]) -> Option<()> {
    std::fs::write(path, bytes).ok()
}

/// Returns the object whose blob it was (`None`: a scene's).
fn replace_blob(t: &TemplateDb, rest: &[u8]) -> Option<Option<usize>> {
    use ringaug_db::records::{ObjectIndex, SceneIndex};
    let (&which, content) = rest.split_first()?;
    let mut scenes: SceneIndex = serde_json::from_slice(&t.files[1].1).ok()?;
    let mut objects: ObjectIndex = serde_json::from_slice(&t.files[2].1).ok()?;
    let blobs = db_blobs(&scenes, &objects);
    let k = usize::from(which) % blobs.len().max(1);
    let owner = blobs.get(k)?.0;
    let pack = &t.files[if owner.is_none() { 3 } else { 4 }];
    let mut bytes = pack.1.clone();
    bytes.extend_from_slice(content);
    std::fs::write(&pack.0, bytes).ok()?;
    let mut seen = 0;
    for_each_blob(&mut scenes, &mut objects, |_, b| {
        if seen == k {
            b.offset = pack.1.len() as u64;
            b.length = content.len() as u64;
            b.crc32c = crc32c(content);
        }
        seen += 1;
    });
    std::fs::write(&t.files[1].0, serde_json::to_vec(&scenes).ok()?).ok()?;
    std::fs::write(&t.files[2].0, serde_json::to_vec(&objects).ok()?).ok()?;
    Some(owner)
}

fn crc32c(bytes: &[u8]) -> u32 {
    crc32c::crc32c(bytes)
}

/// Opens the database and reads what `ringaug sample` reads: the first frame's raw and empty
/// scene, the first object's model and `object`'s (one whose blob was replaced).
fn read_db(root: &Path, object: Option<usize>) {
    let _ = ringaug_decompose::info(root);
    let Ok(db) = ringaug_recompose::Database::open(root) else { return };
    let _ = db.load_scene(0, false);
    let _ = db.load_scene(0, true);
    for i in [Some(0), object].into_iter().flatten() {
        if i < db.objects().len() {
            let _ = db.model(i);
        }
    }
}

/// The built-in settings, as the CLI and the Python package compile them in.
pub use ringaug_core::settings::DEFAULTS;

/// A `--config` file through the resolver the CLI and the Python package call
/// (`ringaug_core::settings`): TOML merged over the defaults, each library section read into its
/// type (unknown keys refused) and validated, and `[export] size` parsed.
pub fn settings(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(l) = ringaug_core::settings::resolve_text("fuzz.toml", Some(text)) else { return };
    if let Ok(c) = l.section::<ringaug_freespace::GroundConfig>("ground") {
        let _ = c.validate();
    }
    if let Ok(c) = l.section::<ringaug_freespace::FreespaceConfig>("freespace") {
        let _ = c.validate();
    }
    if let Ok(c) = l.section::<ringaug_decompose::BuildConfig>("build") {
        let _ = c.validate();
    }
    if let Ok(c) = l.section::<ringaug_recompose::RecomposeConfig>("recompose") {
        let _ = c.validate();
    }
    if let Some(size) = l.table.get("export").and_then(|e| e.get("size")).and_then(toml::Value::as_str) {
        let _ = size.parse::<ringaug_export::Size>();
    }
}

/// Seeds, all synthetic (the real Waymo frame never goes into the repository; `tools/fuzz` adds
/// it to a working corpus outside it), by target name.
pub mod seeds {
    use super::*;
    use prost::Message as _;

    /// Every target's seeds.
    pub fn all() -> Vec<(&'static str, Vec<Vec<u8>>)> {
        vec![
            ("tfrecord", tfrecord()),
            ("frame", frame()),
            ("range_image", range_image()),
            ("eval_json", eval_json()),
            ("db", db()),
            ("settings", settings()),
            ("v2", v2()),
        ]
    }

    /// Each file of the template v2 root, behind its selector byte.
    pub fn v2() -> Vec<Vec<u8>> {
        let t = template_v2();
        t.files.iter().enumerate().map(|(k, (_, bytes))| [vec![k as u8], bytes.clone()].concat()).collect()
    }

    fn framed(payloads: &[&[u8]]) -> Vec<u8> {
        let mut w = ringaug_decode::RecordWriter::new(Vec::new());
        for p in payloads {
            w.write(p).expect("in-memory record");
        }
        w.into_inner().expect("in-memory records")
    }

    /// Small well-formed files, one cut short, one with a bad payload CRC, one empty record.
    pub fn tfrecord() -> Vec<Vec<u8>> {
        let two = framed(&[b"first payload", b"second"]);
        let mut bad_crc = two.clone();
        if let Some(b) = bad_crc.get_mut(14) {
            *b ^= 0xff;
        }
        let cut = two[..two.len() - 3].to_vec();
        vec![framed(&[b"x"]), two, bad_crc, cut, framed(&[b""]), Vec::new()]
    }

    /// The synthetic frame with its range images cut to their top-left 4 × 16 pixels (the whole
    /// ones are `range_image`'s), without LiDAR, and without cameras either.
    pub fn frame() -> Vec<Vec<u8>> {
        let mut small = synthetic_frame().clone();
        for laser in &mut small.lasers {
            for ri in [laser.ri_return1.as_mut(), laser.ri_return2.as_mut()].into_iter().flatten() {
                ri.range_image_compressed = crop_float(&ri.range_image_compressed, 4, 16).map(|m| zlib(&m));
                ri.camera_projection_compressed =
                    crop_int(&ri.camera_projection_compressed, 4, 16).map(|m| zlib(&m));
                ri.range_image_pose_compressed =
                    crop_float(&ri.range_image_pose_compressed, 4, 16).map(|m| zlib(&m));
            }
        }
        let mut no_lidar = small.clone();
        no_lidar.lasers.clear();
        let mut bare = no_lidar.clone();
        bare.images.clear();
        vec![small.encode_to_vec(), no_lidar.encode_to_vec(), bare.encode_to_vec()]
    }

    fn crop_float(z: &Option<Vec<u8>>, rows: usize, cols: usize) -> Option<Vec<u8>> {
        let m = proto::MatrixFloat::decode(inflate(z.as_deref()?).as_slice()).ok()?;
        let (data, dims) = crop(&m.data, &m.shape?.dims, rows, cols);
        Some(proto::MatrixFloat { data, shape: Some(proto::MatrixShape { dims }) }.encode_to_vec())
    }

    fn crop_int(z: &Option<Vec<u8>>, rows: usize, cols: usize) -> Option<Vec<u8>> {
        let m = proto::MatrixInt32::decode(inflate(z.as_deref()?).as_slice()).ok()?;
        let (data, dims) = crop(&m.data, &m.shape?.dims, rows, cols);
        Some(proto::MatrixInt32 { data, shape: Some(proto::MatrixShape { dims }) }.encode_to_vec())
    }

    fn inflate(bytes: &[u8]) -> Vec<u8> {
        use std::io::Read as _;
        let mut out = Vec::new();
        flate2::read::ZlibDecoder::new(bytes).read_to_end(&mut out).expect("synthetic zlib");
        out
    }

    /// The top-left `rows × cols` of a row-major `[H, W, C]` matrix.
    fn crop<T: Copy>(data: &[T], dims: &[i32], rows: usize, cols: usize) -> (Vec<T>, Vec<i32>) {
        let (w, c) = (dims[1] as usize, dims[2] as usize);
        let rows = rows.min(dims[0] as usize);
        let cols = cols.min(w);
        let mut out = Vec::with_capacity(rows * cols * c);
        for r in 0..rows {
            out.extend_from_slice(&data[(r * w) * c..(r * w + cols) * c]);
        }
        (out, vec![rows as i32, cols as i32, c as i32])
    }

    /// Crops of the TOP LiDAR's first return: range image alone, with camera projections,
    /// with the pose image.
    pub fn range_image() -> Vec<Vec<u8>> {
        let frame = synthetic_frame();
        let top = frame.lasers.iter().find(|l| l.name == Some(1)).and_then(|l| l.ri_return1.as_ref());
        let Some(ri) = top else { return Vec::new() };
        let mut out = Vec::new();
        for (rows, cols) in [(2, 8), (8, 32)] {
            let a = crop_float(&ri.range_image_compressed, rows, cols).unwrap_or_default();
            let b = crop_int(&ri.camera_projection_compressed, rows, cols).unwrap_or_default();
            let c = crop_float(&ri.range_image_pose_compressed, rows, cols).unwrap_or_default();
            out.push(join_return(&a, &[], &[]));
            out.push(join_return(&a, &b, &[]));
            out.push(join_return(&a, &b, &c));
        }
        out
    }

    /// Ground truth, predictions (a shifted copy) and a rig, as `ringaug export` writes them.
    pub fn eval_json() -> Vec<Vec<u8>> {
        let boxes = |dx: f64, score: bool| {
            let list: Vec<serde_json::Value> =
                [("car", 10.0, 2.0), ("pedestrian", -5.0, 8.0), ("bicycle", 30.0, -12.0)]
                    .iter()
                    .map(|(name, x, y)| {
                        let mut b = serde_json::json!({
                            "sample_token": "s0", "translation": [x + dx, y, 0.8], "size": [1.9, 4.5, 1.6],
                            "rotation": [0.96, 0.0, 0.0, 0.28], "velocity": [0.0, 0.0],
                            "detection_name": name, "attribute_name": "", "num_pts": 12
                        });
                        if score {
                            b["detection_score"] = serde_json::json!(0.7);
                        }
                        b
                    })
                    .collect();
            serde_json::json!({"meta": {"use_camera": true}, "results": {"s0": list, "s1": []}}).to_string()
        };
        let rig = serde_json::json!({"cameras": [
            {"name": "FRONT", "yaw_deg": 0.0, "hfov_deg": 50.4},
            {"name": "FRONT_LEFT", "yaw_deg": 45.0, "hfov_deg": 50.4},
            {"name": "SIDE_LEFT", "yaw_deg": 90.0, "hfov_deg": 50.4}]})
        .to_string();
        let join = |parts: &[&str]| parts.join("\0").into_bytes();
        let (gt, pred) = (boxes(0.0, false), boxes(0.4, true));
        vec![join(&[&gt, &pred]), join(&[&gt, &pred, &rig]), join(&[&gt, &gt]), join(&[&gt])]
    }

    /// Each file of the template database, and a few of its blobs of every kind.
    pub fn db() -> Vec<Vec<u8>> {
        use ringaug_db::records::{ObjectIndex, SceneIndex};
        let t = template_db();
        let mut out: Vec<Vec<u8>> =
            (0u8..3).map(|k| [vec![k], t.files[usize::from(k)].1.clone()].concat()).collect();
        let (Ok(scenes), Ok(objects)) = (
            serde_json::from_slice::<SceneIndex>(&t.files[1].1),
            serde_json::from_slice::<ObjectIndex>(&t.files[2].1),
        ) else {
            return out;
        };
        let blobs = db_blobs(&scenes, &objects);
        let mut media_seen = std::collections::BTreeSet::new();
        for (k, (owner, b)) in blobs.iter().enumerate().take(256) {
            // The first blob of each (pack, media, position in its record) kind.
            if !media_seen.insert((owner.is_none(), b.media.clone(), k % 4)) {
                continue;
            }
            let pack = &t.files[if owner.is_none() { 3 } else { 4 }].1;
            let bytes = &pack[b.offset as usize..(b.offset + b.length) as usize];
            out.push([vec![3, k as u8], bytes.to_vec()].concat());
        }
        out
    }

    /// Seeds from a real segment file (never committed: Waymo's dataset terms): the file's first
    /// 4 KiB for `tfrecord` (the framing; whole frames are `frame`'s); each frame whole, without camera images, and with one camera
    /// only, for `frame`.
    pub fn real(tfrecord_bytes: &[u8]) -> Vec<(&'static str, Vec<u8>)> {
        let mut out = vec![("tfrecord", tfrecord_bytes[..tfrecord_bytes.len().min(4096)].to_vec())];
        let options = ReaderOptions::default();
        let reader = RecordReader::new(Cursor::new(tfrecord_bytes), Path::new("real"), options);
        for record in reader.take(4).flatten() {
            let Ok(frame) = proto::Frame::decode(record.data.as_slice()) else { continue };
            out.push(("frame", record.data.clone()));
            let mut bare = frame.clone();
            bare.images.clear();
            out.push(("frame", bare.encode_to_vec()));
            for image in frame.images.iter().take(1) {
                let mut one = bare.clone();
                one.images.push(image.clone());
                out.push(("frame", one.encode_to_vec()));
            }
        }
        out
    }

    /// The defaults and small overrides of each section.
    pub fn settings() -> Vec<Vec<u8>> {
        [
            DEFAULTS,
            "[recompose]\nr_empty = 0.3\n[recompose.rig]\np_on = 1.0
pitch_max_deg = 5.0\n",
            "[export]\nsize = \"320x640\"\n",
            "[freespace]\ncell_m = 0.4\n",
            "[build]\n",
            "",
        ]
        .iter()
        .map(|s| s.as_bytes().to_vec())
        .collect()
    }
}

/// Builds the synthetic frame [`range_image`] decodes against before libFuzzer starts timing.
pub fn warm_up_range_image() {
    let _ = synthetic_ring();
}

/// Builds the template database [`db`] reads before libFuzzer starts timing.
pub fn warm_up_db() {
    let _ = template_db();
}
