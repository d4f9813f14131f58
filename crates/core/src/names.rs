//! Sensor and class names, keyed by Waymo's enum values (never by list position).

use serde::{Deserialize, Serialize};

/// One of the five ring cameras.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum CameraName {
    /// `CameraName.FRONT` = 1.
    Front,
    /// `CameraName.FRONT_LEFT` = 2.
    FrontLeft,
    /// `CameraName.FRONT_RIGHT` = 3.
    FrontRight,
    /// `CameraName.SIDE_LEFT` = 4.
    SideLeft,
    /// `CameraName.SIDE_RIGHT` = 5.
    SideRight,
}

impl CameraName {
    /// All five, in Waymo's (and mmdet3d's) order: FRONT, FRONT_LEFT, FRONT_RIGHT, SIDE_LEFT,
    /// SIDE_RIGHT.
    pub const ALL: [CameraName; 5] =
        [Self::Front, Self::FrontLeft, Self::FrontRight, Self::SideLeft, Self::SideRight];

    /// From the proto enum value; `None` for UNKNOWN and the rear cameras (absent from the data).
    pub fn from_proto(value: i32) -> Option<Self> {
        match value {
            1 => Some(Self::Front),
            2 => Some(Self::FrontLeft),
            3 => Some(Self::FrontRight),
            4 => Some(Self::SideLeft),
            5 => Some(Self::SideRight),
            _ => None,
        }
    }

    /// The proto enum value.
    pub fn to_proto(self) -> i32 {
        self as i32 + 1
    }

    /// Waymo's spelling, e.g. `"FRONT_LEFT"`.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Front => "FRONT",
            Self::FrontLeft => "FRONT_LEFT",
            Self::FrontRight => "FRONT_RIGHT",
            Self::SideLeft => "SIDE_LEFT",
            Self::SideRight => "SIDE_RIGHT",
        }
    }

    /// Parse Waymo's spelling.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.as_str() == s)
    }

    /// Position in [`Self::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

impl std::fmt::Display for CameraName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One of the five LiDARs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum LaserName {
    /// `LaserName.TOP` = 1: the 64-beam long-range LiDAR, with a per-pixel pose.
    Top,
    /// `LaserName.FRONT` = 2.
    Front,
    /// `LaserName.SIDE_LEFT` = 3.
    SideLeft,
    /// `LaserName.SIDE_RIGHT` = 4.
    SideRight,
    /// `LaserName.REAR` = 5.
    Rear,
}

impl LaserName {
    /// All five in enum order (TOP first), the order the official point-cloud code emits.
    pub const ALL: [LaserName; 5] = [Self::Top, Self::Front, Self::SideLeft, Self::SideRight, Self::Rear];

    /// From the proto enum value.
    pub fn from_proto(value: i32) -> Option<Self> {
        match value {
            1 => Some(Self::Top),
            2 => Some(Self::Front),
            3 => Some(Self::SideLeft),
            4 => Some(Self::SideRight),
            5 => Some(Self::Rear),
            _ => None,
        }
    }

    /// The proto enum value.
    pub fn to_proto(self) -> i32 {
        self as i32 + 1
    }

    /// Waymo's spelling.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Top => "TOP",
            Self::Front => "FRONT",
            Self::SideLeft => "SIDE_LEFT",
            Self::SideRight => "SIDE_RIGHT",
            Self::Rear => "REAR",
        }
    }
}

impl std::fmt::Display for LaserName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Waymo's label classes (`Label.Type`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ObjectClass {
    /// TYPE_UNKNOWN = 0.
    Unknown,
    /// TYPE_VEHICLE = 1.
    Vehicle,
    /// TYPE_PEDESTRIAN = 2.
    Pedestrian,
    /// TYPE_SIGN = 3.
    Sign,
    /// TYPE_CYCLIST = 4.
    Cyclist,
}

impl ObjectClass {
    /// Whether objects of this class move (and are removed from empty scenes): vehicles,
    /// pedestrians and cyclists. Signs and unknown objects stay part of the static scene.
    pub fn is_movable(self) -> bool {
        matches!(self, Self::Vehicle | Self::Pedestrian | Self::Cyclist)
    }

    /// From the proto enum value (unrecognised values are `Unknown`).
    pub fn from_proto(value: i32) -> Self {
        match value {
            1 => Self::Vehicle,
            2 => Self::Pedestrian,
            3 => Self::Sign,
            4 => Self::Cyclist,
            _ => Self::Unknown,
        }
    }

    /// The proto enum value.
    pub fn to_proto(self) -> i32 {
        match self {
            Self::Unknown => 0,
            Self::Vehicle => 1,
            Self::Pedestrian => 2,
            Self::Sign => 3,
            Self::Cyclist => 4,
        }
    }

    /// The class named by [`Self::as_str`]; `None` for any other text.
    pub fn parse(s: &str) -> Option<Self> {
        [Self::Unknown, Self::Vehicle, Self::Pedestrian, Self::Sign, Self::Cyclist]
            .into_iter()
            .find(|c| c.as_str() == s)
    }

    /// Lower-case name, as used in ringaug's JSON (`vehicle`, `pedestrian`, …).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Unknown => "unknown",
            Self::Vehicle => "vehicle",
            Self::Pedestrian => "pedestrian",
            Self::Sign => "sign",
            Self::Cyclist => "cyclist",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_names_round_trip() {
        for c in [
            ObjectClass::Unknown,
            ObjectClass::Vehicle,
            ObjectClass::Pedestrian,
            ObjectClass::Sign,
            ObjectClass::Cyclist,
        ] {
            assert_eq!(ObjectClass::parse(c.as_str()), Some(c));
        }
        assert_eq!(ObjectClass::parse("car"), None);
    }
}
