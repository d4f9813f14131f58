//! v2 against v1: the same segment written both ways decodes to the same ring frames; our
//! schemas are Waymo's; Waymo's own public v2 sample decodes to the poses it holds; bad input
//! gets errors that name the file, the component, the row group and the row.
#![allow(clippy::unwrap_used, missing_docs)]

use arrow_schema::DataType;
use ringaug_decode::{FrameReader, ReaderOptions, RingFrame, point_cloud};
use ringaug_decode_v2::{Component, Dataset, V2Error, convert_tfrecord};
use std::path::{Path, PathBuf};

fn sample_path() -> PathBuf {
    if let Ok(p) = std::env::var("RINGAUG_SAMPLE") {
        return PathBuf::from(p);
    }
    let p =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/pvps_data_one_frame.tfrecord");
    assert!(p.exists(), "sample frame not found at {} (set RINGAUG_SAMPLE)", p.display());
    p
}

fn v1_frames(path: &Path) -> Vec<RingFrame> {
    FrameReader::open(path, ReaderOptions::default()).unwrap().collect::<Result<_, _>>().unwrap()
}

fn v2_frames(root: &Path, segment: &str) -> Vec<RingFrame> {
    Dataset::open(root).unwrap().frames(segment).unwrap().collect::<Result<_, _>>().unwrap()
}

fn synthetic(dir: &Path, frames: usize) -> (PathBuf, PathBuf, String) {
    let cfg =
        ringaug_synth::SynthConfig { frames, seed: 5, scale: 0.25, write_truth: false, ..Default::default() };
    let out = ringaug_synth::generate_segment(dir, &cfg).unwrap();
    let root = dir.join("v2");
    let converted = convert_tfrecord(&out.tfrecord, &root).unwrap();
    assert_eq!(converted.frames, frames);
    (out.tfrecord, root, converted.segment)
}

/// Everything a ring frame holds, compared field by field; LiDAR points within 1 mm (v2 stores
/// the same range images decompressed, so they come out identical here).
fn assert_same(a: &RingFrame, b: &RingFrame) -> (usize, f64) {
    assert_eq!(a.segment, b.segment);
    assert_eq!(a.timestamp_micros, b.timestamp_micros);
    assert_eq!(a.global_from_vehicle, b.global_from_vehicle);
    assert_eq!(a.cameras.keys().collect::<Vec<_>>(), b.cameras.keys().collect::<Vec<_>>());
    for (name, ca) in &a.cameras {
        let cb = &b.cameras[name];
        assert_eq!(ca.model, cb.model, "{name}");
        assert_eq!(ca.rolling_shutter_direction, cb.rolling_shutter_direction, "{name}");
        assert!(ca.jpeg == cb.jpeg, "{name}: JPEG bytes differ");
        assert_eq!(ca.timing, cb.timing, "{name}");
        assert_eq!(ca.panoptic, cb.panoptic, "{name}");
    }
    assert_eq!(a.lidar_calibrations, b.lidar_calibrations);
    assert_eq!(a.labels, b.labels);
    assert_eq!(a.projected_labels, b.projected_labels);
    assert_eq!(a.camera_labels, b.camera_labels);
    assert_eq!(a.conditions, b.conditions);
    assert_eq!(a.lidar_scans.keys().collect::<Vec<_>>(), b.lidar_scans.keys().collect::<Vec<_>>());
    let (pa, pb) = (point_cloud(a).unwrap(), point_cloud(b).unwrap());
    assert_eq!(pa.len(), pb.len());
    let mut worst = 0.0f64;
    for (p, q) in pa.iter().zip(&pb) {
        worst = worst.max((p.position - q.position).norm());
        assert_eq!((p.laser, p.return_index, p.row, p.col), (q.laser, q.return_index, q.row, q.col));
        assert_eq!(
            (p.range, p.intensity, p.elongation, p.in_no_label_zone),
            (q.range, q.intensity, q.elongation, q.in_no_label_zone)
        );
        assert_eq!(p.camera_projections, q.camera_projections);
    }
    assert!(worst <= 1e-3, "a point moved {worst} m");
    (pa.len(), worst)
}

#[test]
fn synthetic_segment_decodes_the_same_from_v1_and_v2() {
    let dir = tempfile::tempdir().unwrap();
    let (tfrecord, root, segment) = synthetic(dir.path(), 3);
    let (a, b) = (v1_frames(&tfrecord), v2_frames(&root, &segment));
    assert_eq!(a.len(), 3);
    assert_eq!(b.len(), 3);
    let mut points = 0;
    for (fa, fb) in a.iter().zip(&b) {
        assert!(
            !fa.lidar_scans.is_empty() && !fa.labels.is_empty(),
            "the synthetic frame has LiDAR and labels"
        );
        let (n, worst) = assert_same(fa, fb);
        points += n;
        println!("frame {}: {n} points, worst point difference {worst:.2e} m", fa.timestamp_micros);
    }
    assert!(points > 100_000, "{points} points");
    let missing = Dataset::open(&root).unwrap().frames(&segment).unwrap().missing().to_vec();
    // The synthetic world has no panoptic masks, 2D labels or camera-synced boxes.
    assert_eq!(
        missing,
        [
            Component::CameraSegmentation,
            Component::LidarCameraSyncedBox,
            Component::CameraBox,
            Component::ProjectedLidarBox
        ]
    );
}

#[test]
fn real_frame_decodes_the_same_from_v1_and_v2() {
    // Cameras, calibrations, 2D and projected labels, panoptic masks and stats of a real frame.
    let dir = tempfile::tempdir().unwrap();
    let converted = convert_tfrecord(&sample_path(), dir.path()).unwrap();
    let a = v1_frames(&sample_path());
    let b = v2_frames(dir.path(), &converted.segment);
    assert_eq!((a.len(), b.len()), (1, 1));
    assert_same(&a[0], &b[0]);
    assert_eq!(b[0].labels.len(), 75);
    assert_eq!(b[0].projected_labels.values().map(Vec::len).sum::<usize>(), 62);
    assert_eq!(b[0].camera_labels.values().map(Vec::len).sum::<usize>(), 66);
    assert!(b[0].cameras.values().all(|c| c.panoptic.is_some()));
}

fn arrow_type_name(t: &DataType) -> String {
    match t {
        DataType::Int8 => "int8".into(),
        DataType::Int32 => "int32".into(),
        DataType::Int64 => "int64".into(),
        DataType::Float32 => "float".into(),
        DataType::Float64 => "double".into(),
        DataType::Utf8 => "string".into(),
        DataType::Binary => "binary".into(),
        DataType::Boolean => "bool".into(),
        DataType::List(f) => format!("list<item: {}>", arrow_type_name(f.data_type())),
        DataType::FixedSizeList(f, n) => {
            format!("fixed_size_list<item: {}>[{n}]", arrow_type_name(f.data_type()))
        }
        other => format!("{other}"),
    }
}

#[test]
fn schemas_are_waymos() {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/waymo_v2_schemas.txt"),
    )
    .unwrap();
    let mut waymo: std::collections::BTreeMap<String, Vec<String>> = Default::default();
    let mut current = None;
    for line in text.lines().filter(|l| !l.starts_with("# ")) {
        if let Some(class) = line.strip_prefix("## ") {
            current = Some(class.to_owned());
            waymo.insert(class.to_owned(), Vec::new());
        } else if let Some(c) = &current {
            waymo.get_mut(c).unwrap().push(line.to_owned());
        }
    }
    assert_eq!(waymo.len(), Component::ALL.len());
    for c in Component::ALL {
        let ours: Vec<String> = c
            .schema()
            .fields()
            .iter()
            .map(|f| format!("{} {}", f.name(), arrow_type_name(f.data_type())))
            .collect();
        assert_eq!(&ours, &waymo[c.class()], "{c}");
    }
}

/// Waymo's public v2 test file (`v2/testdata/dataset/vehicle_pose/…parquet` of the
/// waymo-open-dataset repository, 199 poses stored as float32): fetched by `tools/fetch-sample`
/// to `target/sample/v2/`, never committed (Waymo's dataset terms). The expected values were
/// read with pyarrow, an independent reader.
#[test]
fn waymos_public_vehicle_pose_sample_decodes_to_its_poses() {
    let root = std::env::var("RINGAUG_V2_SAMPLE")
        .map(PathBuf::from)
        .unwrap_or_else(|_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../target/sample/v2"));
    let segment = "10023947602400723454_1120_000_1140_000";
    if !root.join("vehicle_pose").join(format!("{segment}.parquet")).is_file() {
        println!(
            "SKIPPED: Waymo's v2 vehicle_pose sample is not at {} (run tools/fetch-sample)",
            root.display()
        );
        return;
    }
    let dataset = Dataset::open(&root).unwrap();
    assert_eq!(dataset.segments(), [segment]);
    let poses = dataset.vehicle_poses(segment).unwrap();
    assert_eq!(poses.len(), 199);
    let expect = |ts: i64, row_major: [f64; 16], got: &(i64, ringaug_geometry::Rigid3<_, _>)| {
        assert_eq!(got.0, ts);
        for (a, b) in got.1.to_row_major().iter().zip(row_major) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
    };
    expect(
        1_552_440_195_362_591,
        [
            0.6990588307380676,
            0.7150334119796753,
            0.006630366668105125,
            860.5947875976562,
            -0.7150575518608093,
            0.6989825963973999,
            0.010772178880870342,
            15568.6748046875,
            0.0030679567717015743,
            -0.01227148063480854,
            0.9999200105667114,
            -651.4409790039062,
            0.0,
            0.0,
            0.0,
            1.0,
        ],
        &poses[0],
    );
    expect(
        1_552_440_215_162_553,
        [
            0.7051328420639038,
            0.7089464664459229,
            0.013512448407709599,
            866.03662109375,
            -0.7090648412704468,
            0.7050975561141968,
            0.008029734715819359,
            15563.5380859375,
            -0.0038349428214132786,
            -0.015243232250213623,
            0.9998764395713806,
            -651.468994140625,
            0.0,
            0.0,
            0.0,
            1.0,
        ],
        &poses[198],
    );
    assert!(poses.windows(2).all(|w| w[0].0 < w[1].0));
    // Without the other components it is no ring segment, and says which one it lacks.
    let err = dataset.frames(segment).err().unwrap().to_string();
    assert!(err.contains("component camera_calibration is missing"), "{err}");
}

fn expect_err(root: &Path, segment: &str) -> String {
    let frames = match Dataset::open(root).and_then(|d| d.frames(segment)) {
        Err(e) => return e.to_string(),
        Ok(f) => f,
    };
    for f in frames {
        if let Err(e) = f {
            return e.to_string();
        }
    }
    panic!("no error");
}

#[test]
fn bad_input_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let (_, root, segment) = synthetic(dir.path(), 2);
    let file = |c: Component| root.join(c.tag()).join(format!("{segment}.parquet"));
    let fresh = |name: &str| {
        let copy = dir.path().join(name);
        copy_tree(&root, &copy);
        copy
    };

    // A truncated file.
    let cut = fresh("cut");
    let image = cut.join("camera_image").join(format!("{segment}.parquet"));
    let bytes = std::fs::read(&image).unwrap();
    std::fs::write(&image, &bytes[..bytes.len() / 2]).unwrap();
    let e = expect_err(&cut, &segment);
    assert!(
        e.contains(&image.display().to_string())
            && e.contains("(camera_image)")
            && e.contains("not a readable Parquet file"),
        "{e}"
    );

    // A text file in place of a component.
    let text = fresh("text");
    std::fs::write(text.join("lidar_box").join(format!("{segment}.parquet")), "not parquet\n").unwrap();
    let e = expect_err(&text, &segment);
    assert!(e.contains("(lidar_box)") && e.contains("not a readable Parquet file"), "{e}");

    // A missing required component; a second segment without the problem still reads.
    let missing = fresh("missing");
    std::fs::remove_file(missing.join("camera_calibration").join(format!("{segment}.parquet"))).unwrap();
    let e = expect_err(&missing, &segment);
    assert!(e.contains(&format!("segment {segment}: component camera_calibration is missing")), "{e}");
    let (_, other_root, other) = synthetic(&dir.path().join("other"), 1);
    for c in Component::ALL {
        let from = other_root.join(c.tag()).join(format!("{other}.parquet"));
        if from.is_file() {
            std::fs::copy(&from, missing.join(c.tag()).join(format!("{other}.parquet"))).unwrap();
        }
    }
    assert_eq!(v2_frames(&missing, &other).len(), 1);

    // A LiDAR without its calibration.
    let no_cal = fresh("no_cal");
    std::fs::remove_file(no_cal.join("lidar_calibration").join(format!("{segment}.parquet"))).unwrap();
    assert!(expect_err(&no_cal, &segment).contains("component lidar_calibration is missing"));

    // A component with a column missing: vehicle_pose rewritten without its transform.
    let no_col = fresh("no_col");
    rewrite_without(
        &no_col.join("vehicle_pose").join(format!("{segment}.parquet")),
        Component::VehiclePose,
        "world_from_vehicle.transform",
    );
    let e = expect_err(&no_col, &segment);
    assert!(
        e.contains("(vehicle_pose): no column `[VehiclePoseComponent].world_from_vehicle.transform`"),
        "{e}"
    );

    // Timestamps that disagree: the camera images of a frame vehicle_pose does not have.
    let shifted = fresh("shifted");
    shift_timestamps(&shifted.join("camera_image").join(format!("{segment}.parquet")), 1);
    let e = expect_err(&shifted, &segment);
    assert!(
        e.contains("(camera_image), row group 0, row 0: timestamp")
            && e.contains("is not a frame of vehicle_pose"),
        "{e}"
    );

    // Not a root at all.
    let e = Dataset::open(dir.path()).err().unwrap().to_string();
    assert!(e.contains("not a Waymo v2 dataset root"), "{e}");
    assert!(matches!(Dataset::open(&file(Component::Stats)), Err(V2Error::NotARoot { .. })));
}

fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.path().is_dir() {
            copy_tree(&e.path(), &to.join(e.file_name()));
        } else {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

fn read_batches(path: &Path) -> Vec<arrow_array::RecordBatch> {
    let f = std::fs::File::open(path).unwrap();
    parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(f)
        .unwrap()
        .build()
        .unwrap()
        .collect::<Result<_, _>>()
        .unwrap()
}

fn write_batches(path: &Path, batches: &[arrow_array::RecordBatch]) {
    let f = std::fs::File::create(path).unwrap();
    let mut w = parquet::arrow::ArrowWriter::try_new(f, batches[0].schema(), None).unwrap();
    for b in batches {
        w.write(b).unwrap();
    }
    w.close().unwrap();
}

fn rewrite_without(path: &Path, c: Component, field: &str) {
    let name = c.column(field);
    let batches: Vec<_> = read_batches(path)
        .into_iter()
        .map(|b| {
            let i = b.schema().index_of(&name).unwrap();
            let mut b = b;
            b.remove_column(i);
            b
        })
        .collect();
    write_batches(path, &batches);
}

fn shift_timestamps(path: &Path, by: i64) {
    use arrow_array::cast::AsArray;
    use arrow_array::types::Int64Type;
    let batches: Vec<_> = read_batches(path)
        .into_iter()
        .map(|b| {
            let i = b.schema().index_of("key.frame_timestamp_micros").unwrap();
            let shifted: arrow_array::Int64Array =
                b.column(i).as_primitive::<Int64Type>().iter().map(|v| v.map(|t| t + by)).collect();
            let mut cols = b.columns().to_vec();
            cols[i] = std::sync::Arc::new(shifted);
            arrow_array::RecordBatch::try_new(b.schema(), cols).unwrap()
        })
        .collect();
    write_batches(path, &batches);
}
