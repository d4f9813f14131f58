//! One camera's pixels: what a database scene, a neighbouring frame's static view, a recomposed
//! sample, a written view, a frame being decomposed and a synthetic render all hold, in one type
//! ([`CameraRgbd`]), and its borrowed form, the input of a re-render ([`RgbdView`]); and the
//! cameras of a sample, a rig of N ≥ 1 ([`Rig`]).

use crate::grid::Grid;
use crate::names::CameraName;
use ringaug_geometry::{CameraModel, PinholeCamera, Point3, Vehicle};

/// One camera's image, depth, object ids and observed mask, row-major over its camera's pixels.
/// The camera is a rectified pinhole everywhere but in the synthetic world's renders through the
/// Waymo lens model (`CameraRgbd<WaymoCameraModel>`), the images its segments store.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraRgbd<C = PinholeCamera> {
    /// Which camera.
    pub name: CameraName,
    /// Its model (the database's rectified pinhole, a written view's, or a synthetic lens).
    pub cam: C,
    /// sRGB8, 3 bytes a pixel.
    pub rgb: Vec<u8>,
    /// Depth along the optical axis (m): 0 unknown; −1 a pixel that is no source (a
    /// neighbouring frame's movable objects).
    pub depth: Grid<f32>,
    /// Object ids, 0 = none: in a database scene the frame's k-th movable label (1-based), in a
    /// sample 1 + the object's index, in a written view 1 + the instance's index.
    pub ids: Grid<u16>,
    /// Pixels some source pixel explains: all of them but where a re-render of a moved rig had
    /// to make the pixel up.
    pub observed: Vec<bool>,
}

impl<C: CameraModel> CameraRgbd<C> {
    /// `name`'s pixels through `cam` (row-major, `cam`'s size), every one observed.
    pub fn new(name: CameraName, cam: C, rgb: Vec<u8>, depth: Vec<f32>, ids: Vec<u16>) -> Self {
        let (w, h) = cam.size_px();
        let (width, height) = (w as usize, h as usize);
        debug_assert!(
            rgb.len() == 3 * width * height && depth.len() == width * height && ids.len() == width * height,
            "{name}: buffers of {} colour bytes, {} depths and {} ids for a {width}x{height} camera",
            rgb.len(),
            depth.len(),
            ids.len()
        );
        let observed = vec![true; depth.len()];
        let depth = Grid { width, height, data: depth };
        let ids = Grid { width, height, data: ids };
        Self { name, cam, rgb, depth, ids, observed }
    }

    /// Width and height (px).
    pub fn size(&self) -> (usize, usize) {
        let (w, h) = self.cam.size_px();
        (w as usize, h as usize)
    }

    /// The flat index of pixel (col, row).
    #[inline]
    pub fn index(&self, col: usize, row: usize) -> usize {
        row * self.cam.size_px().0 as usize + col
    }
}

impl CameraRgbd {
    /// The borrowed RGB-D of this camera.
    pub fn view(&self) -> RgbdView<'_> {
        RgbdView { cam: &self.cam, rgb: &self.rgb, depth: &self.depth, ids: &self.ids }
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

/// The cameras of a sample, N ≥ 1 of them, in order, no name twice: each camera's name and model
/// (intrinsics, `vehicle_from_camera`, image size). Waymo's five-camera ring is the default rig of
/// a database, FRONT alone the paper's Waymo-Mono; a rig of rectified pinholes
/// (`Rig<PinholeCamera>`) is what samples are rendered for, the Waymo lens models
/// (`Rig<WaymoCameraModel>`) are what a segment was recorded with.
#[derive(Clone, Debug, PartialEq)]
pub struct Rig<C = PinholeCamera> {
    cameras: Vec<(CameraName, C)>,
}

/// A rig that cannot be: no camera, one twice, or one its source lacks.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RigError {
    /// No camera at all.
    #[error("a rig needs at least one camera")]
    Empty,
    /// A camera named twice.
    #[error("camera {0} is in the rig twice")]
    Twice(CameraName),
    /// A camera the rig asked for that its source does not have.
    #[error("no camera {0} to take into the rig (there are: {1})")]
    Missing(CameraName, String),
}

impl<C> Rig<C> {
    /// The rig of `cameras`, in their order.
    pub fn new(cameras: Vec<(CameraName, C)>) -> Result<Self, RigError> {
        if cameras.is_empty() {
            return Err(RigError::Empty);
        }
        for (i, (n, _)) in cameras.iter().enumerate() {
            if cameras[..i].iter().any(|(m, _)| m == n) {
                return Err(RigError::Twice(*n));
            }
        }
        Ok(Self { cameras })
    }

    /// How many cameras (≥ 1).
    pub fn len(&self) -> usize {
        self.cameras.len()
    }

    /// Never: a rig has a camera.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The cameras, in order.
    pub fn iter(&self) -> std::slice::Iter<'_, (CameraName, C)> {
        self.cameras.iter()
    }

    /// The cameras as a slice, in order.
    pub fn as_slice(&self) -> &[(CameraName, C)] {
        &self.cameras
    }

    /// Their names, in order.
    pub fn names(&self) -> Vec<CameraName> {
        self.cameras.iter().map(|(n, _)| *n).collect()
    }

    /// The camera `name`, if the rig has it.
    pub fn get(&self, name: CameraName) -> Option<&C> {
        self.cameras.iter().find(|(n, _)| *n == name).map(|(_, c)| c)
    }

    /// The cameras of this rig that `names` lists (`None`: all), in this rig's order; an error
    /// names one it lacks ([`RigError::Missing`]), and an empty list is [`RigError::Empty`].
    pub fn subset(&self, names: Option<&[CameraName]>) -> Result<Self, RigError>
    where
        C: Clone,
    {
        let Some(names) = names else { return Ok(self.clone()) };
        if let Some(&missing) = names.iter().find(|n| self.get(**n).is_none()) {
            let have: Vec<&str> = self.cameras.iter().map(|(n, _)| n.as_str()).collect();
            return Err(RigError::Missing(missing, have.join(", ")));
        }
        Self::new(self.cameras.iter().filter(|(n, _)| names.contains(n)).cloned().collect())
    }

    /// The same cameras, each model mapped by `f`.
    pub fn map<D>(&self, mut f: impl FnMut(CameraName, &C) -> D) -> Rig<D> {
        Rig { cameras: self.cameras.iter().map(|(n, c)| (*n, f(*n, c))).collect() }
    }
}

impl<C: CameraModel> Rig<C> {
    /// Whether a vehicle-frame point lands inside some camera's image.
    pub fn sees(&self, p: Point3<Vehicle>) -> bool {
        self.cameras.iter().any(|(_, c)| c.sees(p))
    }
}

impl<C: Clone> Rig<C> {
    /// The rig of the cameras whose pixels `views` hold, in their order.
    pub fn of_views(views: &[CameraRgbd<C>]) -> Result<Self, RigError> {
        Self::new(views.iter().map(|v| (v.name, v.cam.clone())).collect())
    }
}

impl<C> std::ops::Index<usize> for Rig<C> {
    type Output = (CameraName, C);
    fn index(&self, i: usize) -> &Self::Output {
        &self.cameras[i]
    }
}

impl<'a, C> IntoIterator for &'a Rig<C> {
    type Item = &'a (CameraName, C);
    type IntoIter = std::slice::Iter<'a, (CameraName, C)>;
    fn into_iter(self) -> Self::IntoIter {
        self.cameras.iter()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use ringaug_geometry::{DMat3, DVec3, PinholeIntrinsics, Rigid3};

    /// A 100 × 80 pinhole at the origin looking along vehicle `x` turned by `yaw_deg` (OpenCV
    /// axes: z forward, x right, y down).
    fn camera(yaw_deg: f64) -> PinholeCamera {
        let (s, c) = yaw_deg.to_radians().sin_cos();
        let forward = DVec3::new(c, s, 0.0);
        let right = DVec3::new(s, -c, 0.0);
        let down = DVec3::new(0.0, 0.0, -1.0);
        PinholeCamera {
            intrinsics: PinholeIntrinsics { f_x_px: 50.0, f_y_px: 50.0, c_x_px: 50.0, c_y_px: 40.0 },
            width_px: 100,
            height_px: 80,
            vehicle_from_camera: Rigid3::from_parts(DMat3::from_cols(right, down, forward), DVec3::ZERO),
        }
    }

    fn ring() -> Rig {
        Rig::new(vec![
            (CameraName::Front, camera(0.0)),
            (CameraName::FrontLeft, camera(45.0)),
            (CameraName::FrontRight, camera(-45.0)),
        ])
        .unwrap()
    }

    #[test]
    fn a_subset_keeps_the_rigs_order_and_names_what_is_missing() {
        let rig = ring();
        let sub = rig.subset(Some(&[CameraName::FrontRight, CameraName::Front])).unwrap();
        assert_eq!(sub.names(), vec![CameraName::Front, CameraName::FrontRight]);
        assert_eq!(sub.get(CameraName::FrontRight), rig.get(CameraName::FrontRight));
        assert_eq!(rig.subset(None).unwrap(), rig);
        let err = rig.subset(Some(&[CameraName::SideLeft])).unwrap_err();
        assert_eq!(err, RigError::Missing(CameraName::SideLeft, "FRONT, FRONT_LEFT, FRONT_RIGHT".into()));
    }

    #[test]
    fn a_rig_has_a_camera_and_none_twice() {
        assert_eq!(Rig::<PinholeCamera>::new(Vec::new()).unwrap_err(), RigError::Empty);
        let twice = Rig::new(vec![(CameraName::Front, camera(0.0)), (CameraName::Front, camera(10.0))]);
        assert_eq!(twice.unwrap_err(), RigError::Twice(CameraName::Front));
    }

    #[test]
    fn a_rig_sees_what_one_of_its_cameras_images() {
        let rig = ring();
        // Half field of view 45° about each axis: ahead, 60° left, never behind or 90° right.
        assert!(rig.sees(Point3::new(10.0, 0.0, 0.0)));
        assert!(rig.sees(Point3::new(10.0, 17.0, 0.0)));
        assert!(!rig.sees(Point3::new(-10.0, 0.0, 0.0)));
        assert!(!rig.sees(Point3::new(0.0, -10.0, 0.0)));
        let front = rig.subset(Some(&[CameraName::Front])).unwrap();
        assert!(!front.sees(Point3::new(10.0, 17.0, 0.0)));
    }

    #[test]
    fn a_camera_rgbd_indexes_its_pixels_row_major() {
        let cam = camera(0.0);
        let n = 100 * 80;
        let v = CameraRgbd::new(CameraName::Front, cam, vec![0; n * 3], vec![0.0; n], vec![0; n]);
        assert_eq!(v.size(), (100, 80));
        assert_eq!(v.index(3, 2), 203);
        assert_eq!((v.depth.width, v.depth.height, v.ids.len()), (100, 80, n));
        assert_eq!(Rig::of_views(std::slice::from_ref(&v)).unwrap().names(), vec![CameraName::Front]);
    }
}
