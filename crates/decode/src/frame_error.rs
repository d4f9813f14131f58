//! Why a decoded `Frame` cannot be used: the error of the typed frame and of the LiDAR
//! calibrations it holds (its own module, so that `frame` and `lidar` do not import each other).

use ringaug_geometry::{CameraError, TransformError};

/// Why a decoded `Frame` message cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    /// The payload is not a valid `Frame` protobuf.
    #[error("not a valid Frame message: {0}")]
    Protobuf(#[from] prost::DecodeError),
    /// A required field is absent.
    #[error("missing field {0}")]
    Missing(&'static str),
    /// A transform is not a rigid motion.
    #[error("{what}: {source}")]
    Transform {
        /// Which transform.
        what: String,
        /// Why.
        #[source]
        source: TransformError,
    },
    /// A camera calibration is unusable.
    #[error("calibration of camera {camera}: {source}")]
    Camera {
        /// Which camera.
        camera: String,
        /// Why.
        #[source]
        source: CameraError,
    },
    /// Two entries for the same sensor.
    #[error("duplicate entry for {0}")]
    Duplicate(String),
    /// Any other inconsistency.
    #[error("{0}")]
    Invalid(String),
}
