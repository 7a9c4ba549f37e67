//! The backend's ROS 2 message types and their encapsulated CDR encoding.
//!
//! A payload is a 4-byte encapsulation header (`00 01 00 00`: plain CDR, little endian;
//! `00 00 00 00`: big endian) and the message in plain CDR, aligned from the byte after the
//! header. [`decode`] takes either byte order, ignores what padding holds and any bytes
//! after the message (rclpy leaves both), and refuses anything shorter than the message
//! claims: every length in the payload is checked against the bytes actually there before
//! anything is copied, so a hostile length costs an error, not memory. [`encode`] writes
//! little endian with zero padding, as ROS 2 on x86 and ARM does.

use byteorder::{BigEndian, LittleEndian};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// Plain CDR, little endian.
pub const CDR_LE: [u8; 4] = [0, 1, 0, 0];
/// Plain CDR, big endian.
pub const CDR_BE: [u8; 4] = [0, 0, 0, 0];

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum CdrError {
    #[error("a CDR payload needs its 4-byte encapsulation header; this one has {0} byte(s)")]
    Short(usize),
    #[error("encapsulation {0:02x}{1:02x} is not plain CDR (0000 big endian, 0001 little endian)")]
    Encapsulation(u8, u8),
    #[error("the CDR message does not decode: {0}")]
    Decode(String),
    #[error("the message does not encode: {0}")]
    Encode(String),
    #[error("image {what}: {why}")]
    Image { what: &'static str, why: String },
}

/// `builtin_interfaces/Time`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

/// `builtin_interfaces/Duration`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Duration {
    pub sec: i32,
    pub nanosec: u32,
}

/// `std_msgs/Header`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// `sensor_msgs/JointState` (`/joint_states`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    pub header: Header,
    pub name: Vec<String>,
    pub position: Vec<f64>,
    pub velocity: Vec<f64>,
    pub effort: Vec<f64>,
}

/// `trajectory_msgs/JointTrajectoryPoint`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectoryPoint {
    pub positions: Vec<f64>,
    pub velocities: Vec<f64>,
    pub accelerations: Vec<f64>,
    pub effort: Vec<f64>,
    pub time_from_start: Duration,
}

/// `trajectory_msgs/JointTrajectory` (`/fr3_arm_controller/joint_trajectory`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointTrajectory {
    pub header: Header,
    pub joint_names: Vec<String>,
    pub points: Vec<JointTrajectoryPoint>,
}

/// `sensor_msgs/Image`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Image {
    pub header: Header,
    pub height: u32,
    pub width: u32,
    pub encoding: String,
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}

impl Image {
    /// Checks that the pixels are what the header says: an 8-bit encoding this backend
    /// reads (`rgb8`, `bgr8`, `mono8`), rows of at least `width` pixels, and exactly
    /// `step × height` bytes. Returns the bytes per pixel.
    pub fn check(&self) -> Result<usize, CdrError> {
        let bad = |what, why: String| Err(CdrError::Image { what, why });
        let channels = match self.encoding.as_str() {
            "rgb8" | "bgr8" => 3,
            "mono8" => 1,
            other => return bad("encoding", format!("{other:?} is not rgb8, bgr8 or mono8")),
        };
        let row = u64::from(self.width) * channels;
        if u64::from(self.step) < row {
            return bad(
                "step",
                format!(
                    "{} bytes per row for {} pixels of {channels} byte(s)",
                    self.step, self.width
                ),
            );
        }
        let want = u64::from(self.step) * u64::from(self.height);
        if self.data.len() as u64 != want {
            return bad(
                "data",
                format!("{} bytes, the header says {want}", self.data.len()),
            );
        }
        Ok(channels as usize)
    }
}

/// A message as an encapsulated CDR payload, little endian.
pub fn encode<T: Serialize>(msg: &T) -> Result<Vec<u8>, CdrError> {
    let body = cdr_encoding::to_vec::<T, LittleEndian>(msg)
        .map_err(|e| CdrError::Encode(e.to_string()))?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&CDR_LE);
    out.extend_from_slice(&body);
    Ok(out)
}

/// A message from an encapsulated CDR payload of either byte order (bytes after the message
/// are ignored).
pub fn decode<T: DeserializeOwned>(payload: &[u8]) -> Result<T, CdrError> {
    let Some((head, body)) = payload.split_first_chunk::<4>() else {
        return Err(CdrError::Short(payload.len()));
    };
    let decoded = match *head {
        [0, 1, _, _] => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        [0, 0, _, _] => cdr_encoding::from_bytes::<T, BigEndian>(body),
        [a, b, _, _] => return Err(CdrError::Encapsulation(a, b)),
    };
    decoded
        .map(|(msg, _consumed)| msg)
        .map_err(|e| CdrError::Decode(e.to_string()))
}
