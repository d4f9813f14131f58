//! What the decomposition computes for a frame, held in memory between its stages (the
//! per-frame work, the fill from other frames, the writer) and by the tests.

use crate::grid::Grid;
use ringaug_core::CameraRgbd;
use ringaug_db::model::ObjectModel;
use ringaug_db::records::QualityFigures;
use ringaug_decode::CameraName;
use ringaug_freespace::{FrameInput, FreespaceBuilder, GroundPlane, StaticEvidence};
use ringaug_geometry::PinholeCamera;
use std::sync::Arc;

/// Everything computed for one camera of one frame (kept in memory for tests and for writing).
#[derive(Clone)]
pub struct CameraProducts {
    /// The camera as recorded, at its working pinhole: rectified image, dense depth and instance
    /// mask as its ids (k = labels[k − 1]); shared with the fill's window of other frames.
    pub raw: Arc<CameraRgbd>,
    /// The empty scene: inpainted (or other frames') image and its depth; no ids.
    pub empty: CameraRgbd,
    /// Whether `empty`'s removed pixels are inpainted yet: [`crate::build::process_frame`]
    /// inpaints them, the streaming build leaves that to the fill ([`crate::fill::fill_frame`]),
    /// which inpaints what no other frame saw once, from the pixels they gave (the inpainting
    /// reads known pixels only, so the bytes are the same).
    pub empty_inpainted: bool,
    /// The pixels the empty scene replaces (the masks grown by the removal dilation); shared
    /// with the fill's window.
    pub removed: Arc<Grid<u8>>,
    /// Per pixel, where the empty scene's colour and depth came from ([`crate::fill::source`]).
    pub empty_source: Grid<u8>,
    /// Per removed pixel, the depth at which its ray leaves the removed objects' boxes
    /// ([`crate::empty::box_exits`]; 0 none): no background estimate is nearer.
    pub exit_depth: Grid<f32>,
}

impl CameraProducts {
    /// Which camera.
    pub fn name(&self) -> CameraName {
        self.raw.name
    }

    /// Its working pinhole.
    pub fn cam(&self) -> &PinholeCamera {
        &self.raw.cam
    }
}

/// An object that passed the filters, before writing.
pub struct ObjectProducts {
    /// Index of its label in the frame.
    pub label: usize,
    /// Model.
    pub model: ObjectModel,
    /// Contributing cameras.
    pub cameras: Vec<CameraName>,
    /// Figures.
    pub figures: QualityFigures,
}

/// Everything computed for one frame.
pub struct FrameProducts {
    /// Cameras.
    pub cameras: Vec<CameraProducts>,
    /// Ground plane.
    pub ground: GroundPlane,
    /// Objects kept.
    pub objects: Vec<ObjectProducts>,
    /// Objects rejected by the filters.
    pub rejected: usize,
    /// What the frame's freespace map is built from, and what it lends to its neighbours'
    /// maps; `None` without LiDAR.
    pub freespace: Option<FreespaceInput>,
}

/// One frame's part of the multi-frame freespace maps ([`ringaug_freespace::history`]).
pub struct FreespaceInput {
    /// Its own returns, ground and boxes.
    pub frame: FrameInput,
    /// Its static returns, for the neighbours.
    pub evidence: StaticEvidence,
    /// The builder of its rig.
    pub builder: std::sync::Arc<FreespaceBuilder>,
}

impl FreespaceInput {
    /// Its map built from its own returns alone (what the map was before it had a history).
    pub fn single_frame_map(&self) -> ringaug_freespace::FreespaceMap {
        let f = &self.frame;
        self.builder.build(&f.points, &f.ground, &f.movable)
    }
}
