//! The frame's freespace map, as stored in the scene database.

use ringaug_decode::RingFrame;
use ringaug_freespace::{FreespaceConfig, FreespaceMap, GroundPlane};
use ringaug_geometry::{Box3, Point3, Vehicle, WaymoCameraModel};

/// The freespace map of a frame as PNG bytes (`None` for a frame without LiDAR points).
pub fn map_png(
    frame: &RingFrame,
    points: &[Point3<Vehicle>],
    ground: &GroundPlane,
    boxes: &[Box3],
    cfg: &FreespaceConfig,
) -> Result<Option<Vec<u8>>, String> {
    if points.is_empty() {
        return Ok(None);
    }
    let cameras: Vec<WaymoCameraModel> = frame.cameras.values().map(|c| c.model).collect();
    let map =
        FreespaceMap::build(points, ground, boxes, &cameras, cfg).map_err(|e| format!("freespace: {e}"))?;
    map.to_png_bytes().map(Some).map_err(|e| format!("freespace: {e}"))
}
