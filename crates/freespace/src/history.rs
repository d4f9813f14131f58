//! Multi-frame evidence: a frame's map built from its own LiDAR and the static returns of its
//! neighbours in time.
//!
//! A segment is 20 s of one street seen from ~200 poses: ground that a car hides in one frame is
//! seen in another. Each frame gives its *static* returns ([`FreespaceBuilder::static_returns`]:
//! outside every movable box of that frame, so a mover leaves no trace where it stood then); the
//! map of frame `i` classifies its own returns together with those of frames `i ± k·stride`
//! (`k·stride ≤ history_frames`, at most `history_max_age_s` apart), moved into frame `i`'s
//! vehicle frame by the poses (`vehicle_i_from_global · global_from_vehicle_j`). Its own movable
//! boxes stay what they were: the footprint where a mover stands *now* is a footprint (the
//! empty-scene map) or occupied (the raw-scene map), whatever other frames saw there.
//!
//! [`HistoryWindow`] streams a segment: frames go in in order, and each comes out (with its
//! evidence) once the frames after it that it needs are in, so memory holds a window, not the
//! segment, and the result never depends on batch sizes or thread counts.

use crate::config::FreespaceConfig;
use crate::ground::GroundPlane;
use crate::map::{FreespaceBuilder, FreespaceMap};
use ringaug_core::PointColumns;
use ringaug_geometry::{Box3, Global, Rigid3, Vehicle};
use std::collections::VecDeque;
use std::sync::Arc;

/// The static returns of one frame, in its own vehicle frame, with its pose and time.
#[derive(Clone, Debug, PartialEq)]
pub struct StaticEvidence {
    /// Capture time (µs).
    pub timestamp_micros: i64,
    /// The frame's pose.
    pub global_from_vehicle: Rigid3<Global, Vehicle>,
    /// Its static returns ([`FreespaceBuilder::static_returns`]), vehicle frame (m).
    pub points: PointColumns,
}

/// What one frame's map is built from.
#[derive(Clone, Debug)]
pub struct FrameInput {
    /// Capture time (µs).
    pub timestamp_micros: i64,
    /// The frame's pose.
    pub global_from_vehicle: Rigid3<Global, Vehicle>,
    /// Its LiDAR returns as its classification uses them ([`FreespaceBuilder::own_returns`];
    /// all of them give the same map), vehicle frame (m).
    pub points: PointColumns,
    /// Its ground plane.
    pub ground: GroundPlane,
    /// Its movable boxes.
    pub movable: Vec<Box3<Vehicle>>,
}

impl FrameInput {
    /// The input of a frame from all its returns `points`, and its evidence for the neighbours'
    /// maps.
    pub fn new(
        builder: &FreespaceBuilder,
        timestamp_micros: i64,
        global_from_vehicle: Rigid3<Global, Vehicle>,
        points: &PointColumns,
        ground: GroundPlane,
        movable: Vec<Box3<Vehicle>>,
    ) -> (Self, StaticEvidence) {
        let evidence = StaticEvidence {
            timestamp_micros,
            global_from_vehicle,
            points: builder.static_returns(points, &ground, &movable),
        };
        let points = builder.own_returns(points, &ground, &movable);
        (Self { timestamp_micros, global_from_vehicle, points, ground, movable }, evidence)
    }
}

/// A frame whose evidence is complete, with the payload it was pushed with.
#[derive(Debug)]
pub struct ReadyFrame<T> {
    /// Position of the frame in the stream (0-based).
    pub position: usize,
    /// The frame.
    pub frame: FrameInput,
    /// Its neighbours' evidence, in stream order.
    pub history: Vec<Arc<StaticEvidence>>,
    /// What the caller pushed with it.
    pub payload: T,
}

impl<T> ReadyFrame<T> {
    /// The map: the frame's own returns and its neighbours' static returns moved into its
    /// vehicle frame, classified against its ground plane and boxes, then completed.
    pub fn build(&self, builder: &FreespaceBuilder) -> FreespaceMap {
        let f = &self.frame;
        builder.build(&merged_points(f, &self.history), &f.ground, &f.movable)
    }

    /// How many returns the neighbours lend.
    pub fn borrowed_points(&self) -> usize {
        self.history.iter().map(|e| e.points.len()).sum()
    }
}

/// The frame's own returns followed by each neighbour's, moved into its vehicle frame.
fn merged_points(f: &FrameInput, history: &[Arc<StaticEvidence>]) -> PointColumns {
    let extra: usize = history.iter().map(|e| e.points.len()).sum();
    let mut out = PointColumns::default();
    for v in [&mut out.x, &mut out.y, &mut out.z] {
        v.reserve(f.points.len() + extra);
    }
    out.x.extend_from_slice(&f.points.x);
    out.y.extend_from_slice(&f.points.y);
    out.z.extend_from_slice(&f.points.z);
    let now_from_global = f.global_from_vehicle.inverse();
    for e in history {
        let now_from_then: Rigid3<Vehicle, Vehicle> = now_from_global * e.global_from_vehicle;
        let r = now_from_then.rotation().to_cols_array().map(|v| v as f32);
        let t = now_from_then.translation().to_array().map(|v| v as f32);
        let p = &e.points;
        for ((&x, &y), &z) in p.x.iter().zip(&p.y).zip(&p.z) {
            out.x.push(r[0] * x + r[3] * y + r[6] * z + t[0]);
            out.y.push(r[1] * x + r[4] * y + r[7] * z + t[1]);
            out.z.push(r[2] * x + r[5] * y + r[8] * z + t[2]);
        }
    }
    out
}

/// Which neighbours a frame takes, from `[freespace]`'s `history_*` settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HistoryRule {
    /// Frames before and after (0: none).
    pub frames: usize,
    /// Every this-many-th.
    pub stride: usize,
    /// Largest time apart (µs).
    pub max_age_micros: i64,
}

impl HistoryRule {
    /// The rule of `cfg`.
    pub fn of(cfg: &FreespaceConfig) -> Self {
        Self {
            frames: cfg.history_frames,
            stride: cfg.history_stride.max(1),
            max_age_micros: (cfg.history_max_age_s * 1e6).round() as i64,
        }
    }

    /// Whether the frame at stream position `j` (time `tj`) lends to the one at `i` (time `ti`).
    pub fn lends(&self, i: usize, ti: i64, j: usize, tj: i64) -> bool {
        let d = i.abs_diff(j);
        d != 0
            && d <= self.frames
            && d.is_multiple_of(self.stride)
            && ti.abs_diff(tj) <= self.max_age_micros as u64
    }
}

/// A sliding window over one segment's frames, in stream order.
#[derive(Debug)]
pub struct HistoryWindow<T> {
    rule: HistoryRule,
    /// Frames waiting for the frames after them: (position, frame, payload).
    pending: VecDeque<(usize, FrameInput, T)>,
    /// Evidence of the frames still needed: (position, evidence).
    evidence: VecDeque<(usize, Arc<StaticEvidence>)>,
    pushed: usize,
}

impl<T> HistoryWindow<T> {
    /// An empty window for `rule`.
    pub fn new(rule: HistoryRule) -> Self {
        Self { rule, pending: VecDeque::new(), evidence: VecDeque::new(), pushed: 0 }
    }

    /// How many frames went in.
    pub fn pushed(&self) -> usize {
        self.pushed
    }

    /// Add the next frame of the segment with its evidence; returns the frames now complete, in
    /// order.
    pub fn push(&mut self, frame: FrameInput, evidence: StaticEvidence, payload: T) -> Vec<ReadyFrame<T>> {
        let position = self.pushed;
        self.pushed += 1;
        if self.rule.frames > 0 {
            self.evidence.push_back((position, Arc::new(evidence)));
        }
        self.pending.push_back((position, frame, payload));
        let mut out = Vec::new();
        while self.pending.front().is_some_and(|(p, _, _)| p + self.rule.frames <= position) {
            out.extend(self.pop());
        }
        out
    }

    /// The frames left at the end of the segment (their windows cut by its end), in order.
    pub fn finish(mut self) -> Vec<ReadyFrame<T>> {
        std::iter::from_fn(|| self.pop()).collect()
    }

    fn pop(&mut self) -> Option<ReadyFrame<T>> {
        let (position, frame, payload) = self.pending.pop_front()?;
        let (rule, t) = (self.rule, frame.timestamp_micros);
        let history = self
            .evidence
            .iter()
            .filter(|(j, e)| rule.lends(position, t, *j, e.timestamp_micros))
            .map(|(_, e)| e.clone())
            .collect();
        // Evidence no later frame can take.
        let next = position + 1;
        while self.evidence.front().is_some_and(|(j, _)| j + rule.frames < next) {
            self.evidence.pop_front();
        }
        Some(ReadyFrame { position, frame, history, payload })
    }
}
