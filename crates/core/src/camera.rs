//! One camera's pixels: what a database scene, a neighbouring frame's static view, a recomposed
//! sample and a written view all hold, in one type ([`CameraRgbd`]), and its borrowed form, the
//! input of a re-render ([`RgbdView`]).

use crate::names::CameraName;
use ringaug_geometry::PinholeCamera;

/// One camera's image, depth, object ids and observed mask, row-major over its pinhole's pixels.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraRgbd {
    /// Which camera.
    pub name: CameraName,
    /// Its pinhole (the database's rectified camera, or a written view's).
    pub cam: PinholeCamera,
    /// sRGB8, 3 bytes a pixel.
    pub rgb: Vec<u8>,
    /// Depth along the optical axis (m): 0 unknown; −1 a pixel that is no source (a
    /// neighbouring frame's movable objects).
    pub depth: Vec<f32>,
    /// Object ids, 0 = none: in a database scene the frame's k-th movable label (1-based), in a
    /// sample 1 + the object's index, in a written view 1 + the instance's index.
    pub ids: Vec<u16>,
    /// Pixels some source pixel explains: all of them but where a re-render of a moved rig had
    /// to make the pixel up.
    pub observed: Vec<bool>,
}

impl CameraRgbd {
    /// `name`'s pixels through `cam`, every one observed.
    pub fn new(name: CameraName, cam: PinholeCamera, rgb: Vec<u8>, depth: Vec<f32>, ids: Vec<u16>) -> Self {
        let observed = vec![true; depth.len()];
        Self { name, cam, rgb, depth, ids, observed }
    }

    /// The borrowed RGB-D of this camera.
    pub fn view(&self) -> RgbdView<'_> {
        RgbdView { cam: &self.cam, rgb: &self.rgb, depth: &self.depth, ids: &self.ids }
    }

    /// Width and height (px).
    pub fn size(&self) -> (usize, usize) {
        (self.cam.width_px as usize, self.cam.height_px as usize)
    }
}

/// One camera's RGB-D, borrowed: the input of a re-render.
#[derive(Clone, Copy, Debug)]
pub struct RgbdView<'a> {
    /// The camera (nominal pose).
    pub cam: &'a PinholeCamera,
    /// sRGB8, row-major.
    pub rgb: &'a [u8],
    /// Depth along the optical axis (m), 0 where unknown, negative where the pixel must not be
    /// used (a neighbouring frame's movable objects).
    pub depth: &'a [f32],
    /// Object ids per pixel (0 = none).
    pub ids: &'a [u16],
}
