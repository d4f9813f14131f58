//! Frame tags: zero-sized types that name the coordinate frame a value lives in.

use std::fmt::Debug;

/// A coordinate frame. Implemented only by the zero-sized tags of this module.
pub trait Frame: Copy + Debug + Default + PartialEq + Send + Sync + 'static {
    /// Human-readable name, used in `Debug` output and error messages.
    const NAME: &'static str;
}

macro_rules! frame {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
        pub struct $name;
        impl Frame for $name {
            const NAME: &'static str = stringify!($name);
        }
    };
}

frame!(
    /// The Waymo vehicle frame of `Frame.pose`: x forward, y left, z up, origin near the rear
    /// axle, z = 0 about road level. Labels, LiDAR points, ground plane and freespace live here.
    Vehicle
);
frame!(
    /// The vehicle frame of a perturbed rig (rig perturbation): where the nominal calibrations
    /// place the moved cameras, so the labels of a perturbed sample live here. The nominal
    /// vehicle frame holds it at `vehicle_from_moved`.
    MovedVehicle
);
frame!(
    /// Waymo's global (ENU-style) world frame. `Frame.pose` is `global_from_vehicle`.
    Global
);
frame!(
    /// A fixed local world frame of one scene (the synthetic generator's site: ground at z = 0,
    /// road along +x). `global_from_world` places it in Waymo's global frame.
    World
);
frame!(
    /// Waymo's camera frame: x along the optical axis (out of the lens), y left, z up.
    WaymoCamera
);
frame!(
    /// The OpenCV camera frame: x right, y down, z along the optical axis. Pinhole intrinsics
    /// (`cam2img`) act on this frame.
    OpenCvCamera
);
frame!(
    /// A LiDAR sensor frame: x forward, y left, z up relative to the sensor. Azimuth is about +z
    /// from +x, counter-clockwise; inclination is the elevation above the sensor's xy plane.
    LidarSensor
);
frame!(
    /// An object's box frame: origin at the box centre, x along its length (heading), y along its
    /// width (left), z up.
    BoxFrame
);
