//! What the decomposition computes for a frame, held in memory between its stages (the
//! per-frame work, the fill from other frames, the writer) and by the tests.

use crate::grid::Grid;
use image::RgbImage;
use ringaug_db::model::ObjectModel;
use ringaug_db::records::QualityFigures;
use ringaug_decode::CameraName;
use ringaug_freespace::{FrameInput, FreespaceBuilder, GroundPlane, StaticEvidence};
use ringaug_geometry::PinholeCamera;

/// Everything computed for one camera of one frame (kept in memory for tests and for writing).
#[derive(Clone)]
pub struct CameraProducts {
    /// Which camera.
    pub name: CameraName,
    /// Working pinhole.
    pub cam: PinholeCamera,
    /// Rectified image.
    pub image: RgbImage,
    /// Dense depth.
    pub depth: Grid<f32>,
    /// Instance mask (k = labels[k − 1]).
    pub mask: Grid<u16>,
    /// Inpainted image.
    pub empty_image: RgbImage,
    /// Empty-scene depth.
    pub empty_depth: Grid<f32>,
    /// The pixels the empty scene replaces (the masks grown by the removal dilation).
    pub removed: Grid<u8>,
    /// Per pixel, where the empty scene's colour and depth came from ([`crate::fill::source`]).
    pub empty_source: Grid<u8>,
    /// Per removed pixel, the depth at which its ray leaves the removed objects' boxes
    /// ([`crate::empty::box_exits`]; 0 none): no background estimate is nearer.
    pub exit_depth: Grid<f32>,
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
