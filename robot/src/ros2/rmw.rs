//! How ROS 2 messages travel over Zenoh: the key expression each topic is published on and
//! the per-sample attachment, as rmw_zenoh (ROS 2 Jazzy's Zenoh middleware) writes them, or
//! as zenoh-bridge-ros2dds maps a DDS graph onto Zenoh. Pure: strings and bytes; the session
//! that uses them is `rb2-franka`'s.
//!
//! rmw_zenoh publishes a topic on `<domain>/<topic without its outer slashes>/<type>/<hash>`,
//! the type in DDS's mangled form (`sensor_msgs::msg::dds_::JointState_`) and the hash the
//! message definition's RIHS01 type hash. A subscriber created by rclcpp drops a sample whose
//! key names another hash, and one that carries no attachment. The attachment is zenoh-ext's
//! serialization of (sequence number: i64, source timestamp in ns: i64, source GID: an array
//! of 16 bytes, written as a sequence, so with its length): 33 bytes. zenoh-bridge-ros2dds
//! instead publishes the raw CDR on the topic's name alone, with no attachment.
//!
//! The three type hashes are the ones rosidl generated for Jazzy's `sensor_msgs` and
//! `trajectory_msgs`; `robot/tests/golden/ros2/type_hashes.txt` holds the values read from the
//! PyPI wheels' type descriptions, and the attachment vectors there are Python Zenoh's
//! serialization (`make_rmw.py`), so both are checked against sources other than this file.

/// One ROS 2 message type as rmw_zenoh names it on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageType {
    /// The interface package, e.g. `sensor_msgs`.
    pub package: &'static str,
    /// The message name, e.g. `JointState`.
    pub name: &'static str,
    /// The RIHS01 type hash of the message definition (ROS 2 Iron and later).
    pub hash: &'static str,
}

impl MessageType {
    /// `package/msg/Name`, as `ros2 topic info` prints it.
    pub fn ros_name(&self) -> String {
        format!("{}/msg/{}", self.package, self.name)
    }

    /// `package::msg::dds_::Name_`: the type segment of an rmw_zenoh key.
    pub fn dds_name(&self) -> String {
        format!("{}::msg::dds_::{}_", self.package, self.name)
    }
}

/// `sensor_msgs/msg/JointState` (Jazzy).
pub const JOINT_STATE: MessageType = MessageType {
    package: "sensor_msgs",
    name: "JointState",
    hash: "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
};

/// `sensor_msgs/msg/Image` (Jazzy).
pub const IMAGE: MessageType = MessageType {
    package: "sensor_msgs",
    name: "Image",
    hash: "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47",
};

/// `trajectory_msgs/msg/JointTrajectory` (Jazzy).
pub const JOINT_TRAJECTORY: MessageType = MessageType {
    package: "trajectory_msgs",
    name: "JointTrajectory",
    hash: "RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e",
};

/// What a topic name or an attachment got wrong.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RmwError {
    #[error(
        "ROS topic {topic:?}: {why} (want an absolute or relative name of tokens \
         [A-Za-z_][A-Za-z0-9_]*, separated by single slashes)"
    )]
    Topic { topic: String, why: &'static str },
    #[error("rmw_zenoh attachment of {len} bytes: {why}")]
    Attachment { len: usize, why: &'static str },
}

/// Which Zenoh convention the ROS 2 graph is reached through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyMapping {
    /// rmw_zenoh (`RMW_IMPLEMENTATION=rmw_zenoh_cpp`, a `rmw_zenohd` router): domain, type
    /// and hash in the key, an attachment on every sample.
    RmwZenoh { domain: u32 },
    /// zenoh-bridge-ros2dds in front of a DDS graph: the topic name alone, no attachment.
    Bridge,
}

impl KeyMapping {
    /// The key a publisher of `ty` on `topic` puts its samples on.
    pub fn publish_key(&self, topic: &str, ty: &MessageType) -> Result<String, RmwError> {
        self.key(topic, ty, ty.hash)
    }

    /// The key expression that hears `ty` on `topic` from any publisher: the hash segment is
    /// a wildcard, so a graph built from other message versions is still heard (and its
    /// bytes are then checked by the decoder, not trusted).
    pub fn subscribe_key(&self, topic: &str, ty: &MessageType) -> Result<String, RmwError> {
        self.key(topic, ty, "*")
    }

    /// Whether samples carry (and must be sent with) rmw_zenoh's attachment.
    pub fn has_attachment(&self) -> bool {
        matches!(self, KeyMapping::RmwZenoh { .. })
    }

    fn key(&self, topic: &str, ty: &MessageType, hash: &str) -> Result<String, RmwError> {
        let name = topic_key(topic)?;
        Ok(match self {
            KeyMapping::RmwZenoh { domain } => {
                format!("{domain}/{name}/{}/{hash}", ty.dds_name())
            }
            KeyMapping::Bridge => name.to_string(),
        })
    }
}

/// A ROS topic name (absolute `/a/b` or relative `a/b`; no substitutions, no `~`) as the
/// middle of a key: without its leading slash. Anything that is not a plain ROS name is
/// refused, so no Zenoh wildcard (`*`, `$*`) or empty chunk can reach a key.
fn topic_key(topic: &str) -> Result<&str, RmwError> {
    let err = |why| RmwError::Topic {
        topic: topic.to_string(),
        why,
    };
    let name = topic.strip_prefix('/').unwrap_or(topic);
    if name.is_empty() {
        return Err(err("empty"));
    }
    for token in name.split('/') {
        let mut chars = token.chars();
        match chars.next() {
            None => return Err(err("an empty token (a doubled or trailing slash)")),
            Some(c) if c.is_ascii_digit() => return Err(err("a token starts with a digit")),
            Some(c) if !(c.is_ascii_alphabetic() || c == '_') => {
                return Err(err("a character outside [A-Za-z0-9_/]"));
            }
            Some(_) => {}
        }
        if !chars.all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(err("a character outside [A-Za-z0-9_/]"));
        }
    }
    Ok(name)
}

/// The length of a source GID (rmw's `RMW_GID_STORAGE_SIZE`).
pub const GID_LEN: usize = 16;

/// The bytes of one encoded attachment.
pub const ATTACHMENT_LEN: usize = 8 + 8 + 1 + GID_LEN;

/// rmw_zenoh's per-sample attachment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Attachment {
    /// The publisher's sample counter, from 1.
    pub sequence_number: i64,
    /// When the sample was published (ns since the Unix epoch, the publisher's clock).
    pub source_timestamp_ns: i64,
    /// The publisher's global id.
    pub source_gid: [u8; GID_LEN],
}

impl Attachment {
    /// zenoh-ext's serialization: i64 LE, i64 LE, the GID as a sequence (LEB128 length 16,
    /// then its bytes).
    pub fn encode(&self) -> [u8; ATTACHMENT_LEN] {
        let mut out = [0u8; ATTACHMENT_LEN];
        let (seq, rest) = out.split_at_mut(8);
        seq.copy_from_slice(&self.sequence_number.to_le_bytes());
        let (ts, rest) = rest.split_at_mut(8);
        ts.copy_from_slice(&self.source_timestamp_ns.to_le_bytes());
        let (len, gid) = rest.split_at_mut(1);
        len.copy_from_slice(&[GID_LEN as u8]);
        gid.copy_from_slice(&self.source_gid);
        out
    }

    /// Reads an attachment a peer sent. Bytes after the GID are ignored (as rmw_zenoh's own
    /// reader does, so a later field appended by a newer rmw_zenoh is not an error).
    pub fn decode(bytes: &[u8]) -> Result<Attachment, RmwError> {
        let err = |why| RmwError::Attachment {
            len: bytes.len(),
            why,
        };
        let Some((head, rest)) = bytes.split_first_chunk::<16>() else {
            return Err(err("shorter than its two 8-byte integers"));
        };
        let (seq, ts) = head.split_at(8);
        let int = |b: &[u8]| {
            <[u8; 8]>::try_from(b)
                .map(i64::from_le_bytes)
                .map_err(|_| err("truncated integer"))
        };
        let (sequence_number, source_timestamp_ns) = (int(seq)?, int(ts)?);
        match rest.split_first() {
            Some((&n, gid)) if usize::from(n) == GID_LEN => {
                let Some(source_gid) = gid.first_chunk::<GID_LEN>() else {
                    return Err(err("the GID is cut short"));
                };
                Ok(Attachment {
                    sequence_number,
                    source_timestamp_ns,
                    source_gid: *source_gid,
                })
            }
            Some(_) => Err(err("the GID's length is not 16")),
            None => Err(err("no GID")),
        }
    }
}
