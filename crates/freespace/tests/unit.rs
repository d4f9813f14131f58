//! Completion on hand-made grids, storage, configuration.
#![allow(clippy::unwrap_used, missing_docs)]

use ringaug_decode::PointColumns;
use ringaug_freespace::{
    CellState, FootprintMode, FrameInput, FreespaceBuilder, FreespaceConfig, FreespaceError, FreespaceMap,
    GroundConfig, GroundPlane, HistoryRule, HistoryWindow, RawGrid, RawState, ReadyFrame, StaticEvidence,
    VisibilityMask, render_png,
};
use ringaug_geometry::{Box3, Global, Point3, Rigid3, Vehicle};

/// 20 × 20 cells of 1 m (±10 m), 1° bins, 0.5 m radial step, no dilation, and unbounded fill
/// gaps: the paper's completion.
fn small_cfg() -> FreespaceConfig {
    FreespaceConfig {
        cells: 20,
        cell_m: 1.0,
        angle_bins: 360,
        radial_step_m: 0.5,
        obstacle_dilation_cells: 0,
        max_fill_gap_m: 100.0,
        max_fill_gap_ratio: 10.0,
        max_shadow_fill_m: 100.0,
        ..FreespaceConfig::default()
    }
}

fn raw_from(cfg: &FreespaceConfig, f: impl Fn(f64, f64) -> RawState) -> RawGrid {
    let n = cfg.cells;
    let grid = ringaug_freespace::Grid { cells: n, cell_m: cfg.cell_m };
    let states = (0..n * n)
        .map(|i| {
            let (x, y) = grid.cell_center(i / n, i % n);
            f(x, y) as u8
        })
        .collect();
    RawGrid::from_states(n, cfg.cell_m, states).unwrap()
}

#[test]
fn polar_completion_fills_rays_and_stops_at_obstacles() {
    let cfg = small_cfg();
    // A ring of ground 2–3 m from the ego, a wall across the front at x ∈ [6, 7] (row 3), and one
    // obstacle cell on the left at (0.5, 5.5); everything else unseen.
    let raw = raw_from(&cfg, |x, y| {
        let rho = x.hypot(y);
        if x == 6.5 || (x == 0.5 && y == 5.5) {
            RawState::Obstacle
        } else if (2.0..=3.0).contains(&rho) {
            RawState::Ground
        } else {
            RawState::Unknown
        }
    });
    let builder = FreespaceBuilder::new(&cfg, VisibilityMask::all_visible(20)).unwrap();
    let map = builder.complete(&raw).unwrap();
    let g = map.grid();
    let mut art = String::new();
    for r in 0..20 {
        for c in 0..20 {
            let (x, y) = g.cell_center(r, c);
            let rho = x.hypot(y);
            let s = map.state(r, c);
            art.push(if s == CellState::Valid { '.' } else { '#' });
            // Observed cells keep their observation.
            match raw.state(r, c) {
                RawState::Ground | RawState::Footprint => assert_eq!(s, CellState::Valid, "({r}, {c})"),
                RawState::Obstacle | RawState::Occupied => assert_eq!(s, CellState::Invalid, "({r}, {c})"),
                RawState::Unknown => {}
            }
            // Inside the ring: before the first ground, the ray starts invalid.
            if rho < 1.5 {
                assert_eq!(s, CellState::Invalid, "inside the ring ({r}, {c})");
            }
            // Behind the wall: invalid.
            if x > 6.5 {
                assert_eq!(s, CellState::Invalid, "behind the wall ({r}, {c})");
            }
            // Between the ring and the wall, and out to the edge elsewhere: free.
            let in_shadow = y > 5.0 && (77.0..=92.0).contains(&y.atan2(x).to_degrees());
            if rho > 3.5 && x < 6.0 && !in_shadow {
                assert_eq!(s, CellState::Valid, "open ground ({r}, {c})");
            }
        }
        art.push('\n');
    }
    // The pole's shadow: the cells straight behind it (y = 6.5 … 9.5 at x = 0.5) are invalid,
    // its neighbours beside it are free.
    for y in [6.5, 7.5, 8.5, 9.5] {
        assert!(!map.is_free(0.5, y), "shadow at y = {y}\n{art}");
    }
    assert!(map.is_free(3.5, 5.5) && map.is_free(-2.5, 5.5), "\n{art}");
    eprintln!("{art}");
}

#[test]
fn completion_with_nothing_seen_is_all_invalid_and_hidden_cells_are_never_valid() {
    let cfg = small_cfg();
    let unseen = raw_from(&cfg, |_, _| RawState::Unknown);
    let builder = FreespaceBuilder::new(&cfg, VisibilityMask::all_visible(20)).unwrap();
    let map = builder.complete(&unseen).unwrap();
    assert_eq!(map.count(CellState::Invalid), 400);

    // All ground, but the rear half hidden (a mask from a "camera" seeing x > 0 only).
    let all_ground = raw_from(&cfg, |_, _| RawState::Ground);
    let camera = front_camera();
    let grid = ringaug_freespace::Grid { cells: 20, cell_m: 1.0 };
    let mask = VisibilityMask::compute(grid, &[camera], &GroundPlane::flat());
    let builder = FreespaceBuilder::new(&cfg, mask).unwrap();
    let map = builder.complete(&all_ground).unwrap();
    for r in 0..20 {
        for c in 0..20 {
            let (x, _) = grid.cell_center(r, c);
            let s = map.state(r, c);
            assert!(s.is_ground_free());
            if x < 0.0 {
                assert_eq!(s, CellState::HiddenFree, "({r}, {c})");
            }
        }
    }
    assert!(map.count(CellState::Valid) > 20, "{}", map.count(CellState::Valid));
    assert!(!map.is_free(-5.0, 0.0) && map.state_at(-5.0, 0.0) == CellState::HiddenFree);
}

/// A forward-looking camera 2 m up at the origin, 1000×1000 px, f = 400 px, no distortion.
fn front_camera() -> ringaug_geometry::WaymoCameraModel {
    ringaug_geometry::WaymoCameraModel::new(
        &[400.0, 400.0, 500.0, 500.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        ringaug_geometry::Rigid3::from_yaw_translation(0.0, ringaug_geometry::DVec3::new(0.0, 0.0, 2.0)),
        1000,
        1000,
    )
    .unwrap()
}

#[test]
fn classify_uses_heights_boxes_and_footprints() {
    let cfg = FreespaceConfig { obstacle_dilation_cells: 0, ..small_cfg() };
    let ground = GroundPlane::from_coefficients(0.0, 0.0, 1.0, 0.1).unwrap(); // z = −0.1
    let car = Box3::<Vehicle> {
        center: Point3::new(5.5, -4.5, 0.65),
        length: 1.9,
        width: 0.9,
        height: 1.5,
        heading: 0.0,
    };
    let pts = vec![
        Point3::<Vehicle>::new(3.5, 3.5, -0.05), // ground (0.05 above the plane)
        Point3::new(-4.5, 2.5, 1.0),             // obstacle
        Point3::new(-4.5, 2.6, -0.1),            // ground in the same cell: obstacle wins
        Point3::new(-6.5, -6.5, 0.04),           // 0.14 above: still ground (tolerance 0.15)
        Point3::new(-7.5, -7.5, 0.1),            // 0.2 above: ignored (between the bands)
        Point3::new(8.5, 8.5, 7.0),              // 7.1 above: ignored (above overhang_max_height_m)
        Point3::new(5.5, -4.5, 1.2),             // on the car: not an obstacle
        Point3::new(5.5, -3.9, 1.0),             // 0.15 m beside the car (margin 0.25): the car's
        Point3::new(f64::NAN, 0.0, 0.0),         // garbage
        Point3::new(50.0, 0.0, 0.0),             // off the grid
    ];
    let builder = FreespaceBuilder::new(&cfg, VisibilityMask::all_visible(20)).unwrap();
    let raw = builder.classify(&PointColumns::from_positions(&pts), &ground, &[car]);
    let g = raw.grid();
    let at = |x: f64, y: f64| {
        let (r, c) = g.cell_of(x, y).unwrap();
        raw.state(r, c)
    };
    assert_eq!(at(3.5, 3.5), RawState::Ground);
    assert_eq!(at(-4.5, 2.5), RawState::Obstacle);
    assert_eq!(at(-6.5, -6.5), RawState::Ground);
    assert_eq!(at(-7.5, -7.5), RawState::Unknown);
    assert_eq!(at(8.5, 8.5), RawState::Unknown);
    assert_eq!(at(5.5, -4.5), RawState::Footprint, "footprint counts as ground");
    assert_eq!(at(5.5, -3.9), RawState::Unknown, "the point beside the car is the car's");
    assert_eq!(raw.count(RawState::Obstacle), 1);
    assert_eq!(raw.count(RawState::Ground), 2, "(3.5, 3.5) and (-6.5, -6.5)");
    assert_eq!(raw.count(RawState::Footprint), 1);

    let occupied = FreespaceConfig { footprints: FootprintMode::Occupied, ..cfg.clone() };
    let builder = FreespaceBuilder::new(&occupied, VisibilityMask::all_visible(20)).unwrap();
    let raw = builder.classify(&PointColumns::from_positions(&pts), &ground, &[car]);
    let (r, c) = g.cell_of(5.5, -4.5).unwrap();
    assert_eq!(raw.state(r, c), RawState::Occupied);
}

#[test]
fn occupied_footprints_are_not_grown_like_obstacles() {
    let cfg =
        FreespaceConfig { obstacle_dilation_cells: 1, footprints: FootprintMode::Occupied, ..small_cfg() };
    // Ground everywhere within 8 m, an occupied footprint at (4.5, 0.5), an observed obstacle at
    // (-4.5, 0.5).
    let raw = raw_from(&cfg, |x, y| match (x, y) {
        (4.5, 0.5) => RawState::Occupied,
        (-4.5, 0.5) => RawState::Obstacle,
        _ if x.hypot(y) <= 8.0 => RawState::Ground,
        _ => RawState::Unknown,
    });
    let map = FreespaceBuilder::new(&cfg, VisibilityMask::all_visible(20)).unwrap().complete(&raw).unwrap();
    assert!(!map.is_free(4.5, 0.5) && !map.is_free(-4.5, 0.5));
    assert!(map.is_free(4.5, 1.5) && map.is_free(3.5, 0.5), "beside the footprint is free");
    assert!(!map.is_free(-4.5, 1.5) && !map.is_free(-3.5, 0.5), "beside the obstacle is grown");
}

#[test]
fn footprints_carry_the_state_from_before_them_and_fill_gaps_are_bounded() {
    let cfg = FreespaceConfig { max_fill_gap_m: 3.0, max_shadow_fill_m: 3.0, ..small_cfg() };
    // Ground out to 4 m everywhere; a footprint at (5.5, 0.5) and one at (1.5, -1.5) inside the
    // unseen middle; nothing seen beyond 4 m.
    let raw = raw_from(&cfg, |x, y| {
        if (x == 5.5 && y == 0.5) || (x == 0.5 && y == -0.5) {
            RawState::Footprint
        } else if (1.5..=4.0).contains(&x.hypot(y)) {
            RawState::Ground
        } else {
            RawState::Unknown
        }
    });
    let map = FreespaceBuilder::new(&cfg, VisibilityMask::all_visible(20)).unwrap().complete(&raw).unwrap();
    assert!(map.is_free(5.5, 0.5) && map.is_free(0.5, -0.5), "footprints are free");
    // Behind the far footprint the ray goes on as before it (free), 3 m into its shadow.
    assert!(map.is_free(6.5, 0.5) && map.is_free(8.5, 0.5));
    assert!(!map.is_free(9.5, 0.5));
    // Behind the near one, inside the unseen middle, it stays invalid until the ground ring.
    let (r, c) = map.cell_of(0.5, -0.5).unwrap();
    assert_eq!(raw.state(r, c), RawState::Footprint);
    // Elsewhere ground is carried 3 m past the last ground (4 m), not farther.
    assert!(map.is_free(-6.5, 0.5) && map.is_free(0.5, -6.5));
    assert!(!map.is_free(-8.5, 0.5) && !map.is_free(0.5, -9.5));
    // With the gap also limited to half the range of the last ground (bins of 0.5 m: the last
    // ground bin spans 3.5–4 m, so 3 bins, to 5.5 m), only the next cell is filled.
    let cfg = FreespaceConfig { max_fill_gap_ratio: 0.5, ..cfg };
    let map = FreespaceBuilder::new(&cfg, VisibilityMask::all_visible(20)).unwrap().complete(&raw).unwrap();
    assert!(map.is_free(-4.5, 0.5) && !map.is_free(-5.5, 0.5) && !map.is_free(-6.5, 0.5));
}

#[test]
fn high_returns_are_obstacles_only_without_ground() {
    let cfg = small_cfg();
    let pts = vec![
        Point3::<Vehicle>::new(3.5, 3.5, 4.0), // high, alone: a wall's upper part
        Point3::new(-3.5, 3.5, 4.0),           // high over seen ground: a canopy
        Point3::new(-3.5, 3.5, 0.0),
        Point3::new(-5.5, 3.5, 7.0), // above overhang_max_height_m: ignored
    ];
    let builder = FreespaceBuilder::new(&cfg, VisibilityMask::all_visible(20)).unwrap();
    let raw = builder.classify(&PointColumns::from_positions(&pts), &GroundPlane::flat(), &[]);
    let at = |x: f64, y: f64| {
        let (r, c) = raw.grid().cell_of(x, y).unwrap();
        raw.state(r, c)
    };
    assert_eq!(at(3.5, 3.5), RawState::Obstacle);
    assert_eq!(at(-3.5, 3.5), RawState::Ground);
    assert_eq!(at(-5.5, 3.5), RawState::Unknown);
}

#[test]
fn dilation_grows_obstacles_before_completion() {
    let cfg = FreespaceConfig { obstacle_dilation_cells: 1, ..small_cfg() };
    let raw = raw_from(&cfg, |x, y| if x == 4.5 && y == 4.5 { RawState::Obstacle } else { RawState::Ground });
    let map = FreespaceBuilder::new(&cfg, VisibilityMask::all_visible(20)).unwrap().complete(&raw).unwrap();
    for (x, y) in [(3.5, 3.5), (5.5, 5.5), (4.5, 3.5), (5.5, 4.5)] {
        assert!(!map.is_free(x, y), "({x}, {y})");
    }
    assert!(map.is_free(2.5, 4.5) && map.is_free(6.5, 4.5));
    assert_eq!(map.count(CellState::Invalid), 9);
}

#[test]
fn png_round_trip_and_rejections() {
    let states: Vec<u8> = (0..64u32 * 64).map(|i| (i * 7 % 4) as u8).collect();
    let map = FreespaceMap::from_states(64, 0.4, states.clone()).unwrap();
    let bytes = map.to_png_bytes().unwrap();
    let back = FreespaceMap::from_png_bytes(&bytes, 0.4).unwrap();
    assert_eq!(back, map);
    assert_eq!(back.states(), &states[..]);

    let mut bad = states.clone();
    bad[65] = 7;
    assert!(matches!(
        FreespaceMap::from_states(64, 0.4, bad),
        Err(FreespaceError::InvalidValue { value: 7, row: 1, col: 1, .. })
    ));
    assert!(matches!(
        FreespaceMap::from_states(64, 0.4, vec![0; 10]),
        Err(FreespaceError::SizeMismatch { .. })
    ));
    assert!(FreespaceMap::from_png_bytes(b"not a png", 0.4).is_err());
    let rgb = render_png(&map, &[]);
    let mut rgb_png = Vec::new();
    rgb.write_to(&mut std::io::Cursor::new(&mut rgb_png), image::ImageFormat::Png).unwrap();
    let err = FreespaceMap::from_png_bytes(&rgb_png, 0.4).unwrap_err();
    assert!(err.to_string().contains("8-bit grey"), "{err}");
    assert_eq!(rgb.dimensions(), (192, 192));
}

#[test]
fn config_validation_names_the_key() {
    assert!(FreespaceConfig::default().validate().is_ok());
    assert!(GroundConfig::default().validate().is_ok());
    let cases: Vec<(FreespaceConfig, &str)> = vec![
        (FreespaceConfig { cells: 255, ..Default::default() }, "cells"),
        (FreespaceConfig { cell_m: 0.0, ..Default::default() }, "cell_m"),
        (FreespaceConfig { cell_m: f64::NAN, ..Default::default() }, "cell_m"),
        (FreespaceConfig { angle_bins: 4, ..Default::default() }, "angle_bins"),
        (FreespaceConfig { radial_step_m: 0.5, ..Default::default() }, "radial_step_m"),
        (FreespaceConfig { obstacle_min_height_m: 0.1, ..Default::default() }, "obstacle_min_height_m"),
        (FreespaceConfig { obstacle_max_height_m: 0.2, ..Default::default() }, "obstacle_max_height_m"),
        (FreespaceConfig { min_ground_points: 0, ..Default::default() }, "min_ground_points"),
        (FreespaceConfig { box_margin_m: -1.0, ..Default::default() }, "box_margin_m"),
        (FreespaceConfig { obstacle_dilation_cells: 99, ..Default::default() }, "obstacle_dilation_cells"),
    ];
    for (cfg, key) in cases {
        let err = cfg.validate().unwrap_err();
        assert_eq!(err.key, key, "{err}");
        assert!(err.to_string().starts_with(&format!("freespace.{key}: ")), "{err}");
        assert!(FreespaceBuilder::new(&cfg, VisibilityMask::all_visible(cfg.cells)).is_err());
    }
    let g = GroundConfig { candidate_max_range_m: 2.0, ..Default::default() };
    assert_eq!(g.validate().unwrap_err().key, "candidate_max_range_m");
    let g = GroundConfig { iterations: 0, ..Default::default() };
    assert_eq!(g.validate().unwrap_err().to_string(), "ground.iterations: must be in 1..=100000, got 0");
    // A visibility mask of another size.
    assert!(matches!(
        FreespaceBuilder::new(&FreespaceConfig::default(), VisibilityMask::all_visible(8)),
        Err(FreespaceError::SizeMismatch { expected: 256, got: 8 })
    ));
}

#[test]
fn shipped_toml_is_the_default_and_rejects_unknown_keys() {
    // The project's settings file carries these two tables among others.
    #[derive(serde::Deserialize)]
    struct Both {
        ground: GroundConfig,
        freespace: FreespaceConfig,
    }
    let text = include_str!("../../../configs/default.toml");
    let both: Both = toml::from_str(text).unwrap();
    assert_eq!(both.freespace, FreespaceConfig::default());
    assert_eq!(both.ground, GroundConfig::default());
    let typo = text.replace("cells = 256", "cels = 256");
    assert!(toml::from_str::<Both>(&typo).is_err());
    let mode = text.replace("footprints = \"ground\"", "footprints = \"occupied\"");
    assert_eq!(toml::from_str::<Both>(&mode).unwrap().freespace.footprints, FootprintMode::Occupied);
}

/// Frames of a hand-made segment for the history window: frame k at x = 2k m (global), 0.1 s
/// apart, each with one ground return 4 m ahead of it and, in frame 0, a car standing at global
/// x = 10 m with a return on its side.
fn history_frame(builder: &FreespaceBuilder, k: usize) -> (FrameInput, StaticEvidence) {
    let x0 = 2.0 * k as f64;
    let global_from_vehicle =
        Rigid3::<Global, Vehicle>::from_yaw_translation(0.0, ringaug_geometry::DVec3::new(x0, 0.0, 0.0));
    let mut pts = vec![Point3::<Vehicle>::new(4.5, 0.5, 0.0)];
    let mut movable = Vec::new();
    if k == 0 {
        pts.push(Point3::new(10.5, 0.5, 1.0));
        movable.push(Box3 {
            center: Point3::new(10.5, 0.5, 0.75),
            length: 0.9,
            width: 0.9,
            height: 1.5,
            heading: 0.0,
        });
    }
    FrameInput::new(
        builder,
        100_000 * k as i64,
        global_from_vehicle,
        &PointColumns::from_positions(&pts),
        GroundPlane::flat(),
        movable,
    )
}

#[test]
fn history_lends_static_returns_moved_by_the_poses() {
    let cfg =
        FreespaceConfig { history_frames: 4, history_stride: 2, history_max_age_s: 0.35, ..small_cfg() };
    let builder = FreespaceBuilder::new(&cfg, VisibilityMask::all_visible(20)).unwrap();
    let mut window = HistoryWindow::new(HistoryRule::of(&cfg));
    let mut ready = Vec::new();
    for k in 0..6 {
        let (input, evidence) = history_frame(&builder, k);
        let out = window.push(input, evidence, k);
        // A frame comes out once the frames it may take (4 after it) are in, in order.
        assert_eq!(
            out.iter().map(|r| r.payload).collect::<Vec<_>>(),
            if k >= 4 { vec![k - 4] } else { vec![] }
        );
        ready.extend(out);
    }
    ready.extend(window.finish());
    assert_eq!(ready.iter().map(|r| r.position).collect::<Vec<_>>(), vec![0, 1, 2, 3, 4, 5]);
    // Frame 2 takes frames 0 and 4 (stride 2; 0.2 s apart), not 1, 3 (stride) or 6 (none).
    let times = |r: &ReadyFrame<usize>| r.history.iter().map(|e| e.timestamp_micros).collect::<Vec<_>>();
    assert_eq!(times(&ready[2]), vec![0, 400_000]);
    // Frame 1 takes 3 and 5, but 5 is 0.4 s away (more than 0.35 s): only 3.
    assert_eq!(times(&ready[1]), vec![300_000]);
    // Frame 2 stands at x = 4 m: frame 0's ground return (global 4.5) is 0.5 m ahead of it and
    // frame 4's (global 12.5) 8.5 m ahead; its own is at 4.5.
    let map = ready[2].build(&builder);
    for x in [0.5, 4.5, 8.5] {
        let (r, c) = map.cell_of(x, 0.5).unwrap();
        assert_eq!(map.state(r, c), CellState::Valid, "x = {x}");
        let raw = builder.classify(
            &PointColumns::from_positions(&[Point3::new(x, 0.5, 0.0)]),
            &GroundPlane::flat(),
            &[],
        );
        assert_eq!(raw.state(r, c), RawState::Ground);
    }
    // Frame 0's car (global 10.5) lends nothing: no obstacle 6.5 m ahead of frame 2, where the
    // ray carries the ground seen before it.
    assert!(map.is_free(6.5, 0.5));
    assert_eq!(ready[2].borrowed_points(), 2, "one ground return from each of frames 0 and 4");
    // Without a history the map is the frame's own.
    let none = FreespaceConfig { history_frames: 0, ..cfg };
    let mut w0 = HistoryWindow::new(HistoryRule::of(&none));
    let (input, evidence) = history_frame(&builder, 2);
    let r = w0.push(input, evidence, ());
    assert_eq!(r.len(), 1);
    assert!(r[0].history.is_empty());
    assert_eq!(r[0].build(&builder), builder.build(&r[0].frame.points, &GroundPlane::flat(), &[]));
}
