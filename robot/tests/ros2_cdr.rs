//! The ROS 2 messages' CDR against rclpy (robot/tests/golden/ros2/, made by make_cdr.py with
//! PyPI's Jazzy wheels): rclpy's bytes decode to the values it was given (non-zero padding
//! and all), rb2's encoding is the bytes rclpy was checked to read back as those values, and
//! damaged or hostile payloads are typed errors.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::disallowed_methods)] // fixtures

use std::path::PathBuf;

use rb2_robot::ros2::msg::{Duration, Header, Time};
use rb2_robot::ros2::{
    CdrError, Image, JointState, JointTrajectory, JointTrajectoryPoint, decode, encode,
};
use serde::Serialize;
use serde::de::DeserializeOwned;

fn golden(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden/ros2")
        .join(name)
}

fn hex(name: &str) -> Vec<u8> {
    let text = std::fs::read_to_string(golden(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    let text = text.trim();
    (0..text.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&text[i..i + 2], 16).unwrap())
        .collect()
}

fn joints() -> Vec<String> {
    (1..=7).map(|i| format!("fr3_joint{i}")).collect()
}

// The values make_cdr.py builds.
fn expected_joint_state() -> JointState {
    JointState {
        header: Header {
            stamp: Time {
                sec: 12,
                nanosec: 345,
            },
            frame_id: "base".into(),
        },
        name: joints(),
        position: (0..7).map(|i| 0.125 * f64::from(i) - 0.5).collect(),
        velocity: (0..7).map(|i| -0.0625 * f64::from(i)).collect(),
        effort: vec![],
    }
}

fn expected_joint_trajectory() -> JointTrajectory {
    JointTrajectory {
        header: Header {
            stamp: Time { sec: 7, nanosec: 1 },
            frame_id: String::new(),
        },
        joint_names: joints(),
        points: vec![JointTrajectoryPoint {
            positions: (0..7).map(|i| 0.25 * f64::from(i)).collect(),
            time_from_start: Duration {
                sec: 0,
                nanosec: 40_000_000,
            },
            ..JointTrajectoryPoint::default()
        }],
    }
}

fn expected_image() -> Image {
    Image {
        header: Header {
            stamp: Time {
                sec: 3,
                nanosec: 999,
            },
            frame_id: "front".into(),
        },
        height: 2,
        width: 3,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: 9,
        data: (0..18).collect(),
    }
}

/// rclpy's bytes decode to the values; rb2's encoding equals the committed bytes rclpy read
/// back as them (`RB2_BLESS_ROS2=1` rewrites those; then run make_cdr.py to check them).
fn check<T>(name: &str, want: &T)
where
    T: Serialize + DeserializeOwned + PartialEq + std::fmt::Debug,
{
    let from_rclpy: T = decode(&hex(&format!("rclpy_{name}.hex"))).unwrap();
    assert_eq!(&from_rclpy, want, "{name}: rclpy's bytes");
    let ours = encode(want).unwrap();
    let rust = golden(&format!("rust_{name}.hex"));
    if std::env::var_os("RB2_BLESS_ROS2").is_some() {
        let text: String = ours.iter().map(|b| format!("{b:02x}")).collect();
        std::fs::write(&rust, text + "\n").unwrap();
    }
    assert_eq!(
        ours,
        hex(&format!("rust_{name}.hex")),
        "{name}: rb2's encoding is not the one rclpy was checked against"
    );
    let back: T = decode(&ours).unwrap();
    assert_eq!(&back, want, "{name}: round trip");
}

#[test]
fn messages_match_rclpy_both_ways() {
    check("joint_state", &expected_joint_state());
    check("joint_trajectory", &expected_joint_trajectory());
    check("image", &expected_image());
    assert_eq!(expected_image().check(), Ok(3));
}

#[test]
fn trailing_bytes_and_padding_content_are_ignored() {
    let mut bytes = hex("rclpy_joint_state.hex");
    bytes.extend_from_slice(&[0xde, 0xad, 0xbe, 0xef, 1, 2, 3]);
    let js: JointState = decode(&bytes).unwrap();
    assert_eq!(js, expected_joint_state());
    // The three bytes after "base\0" pad the name list's count to 4: any content is padding.
    let mut ours = encode(&expected_joint_state()).unwrap();
    let at = 4 + 8 + 4 + 5;
    for b in &mut ours[at..at + 3] {
        *b = 0xa5;
    }
    assert_eq!(decode::<JointState>(&ours).unwrap(), expected_joint_state());
}

#[test]
fn big_endian_payloads_decode() {
    // The same Time as a big-endian payload.
    let be = [0, 0, 0, 0, 0, 0, 0, 12, 0, 0, 1, 89];
    let t: Time = decode(&be).unwrap();
    assert_eq!(
        t,
        Time {
            sec: 12,
            nanosec: 345
        }
    );
}

#[test]
fn damaged_and_hostile_payloads_are_typed_errors() {
    assert_eq!(decode::<Time>(&[0, 1]), Err(CdrError::Short(2)));
    assert_eq!(
        decode::<Time>(&[0, 7, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8]),
        Err(CdrError::Encapsulation(0, 7))
    );
    let good = hex("rclpy_image.hex");
    // Every cut of a real payload short of the message is an error, never a panic.
    let full = encode(&expected_image()).unwrap();
    for cut in 0..full.len() {
        assert!(decode::<Image>(&full[..cut]).is_err(), "cut at {cut}");
    }
    assert!(decode::<Image>(&good).is_ok());
    // A data length of 4 GiB in a 100-byte payload: refused without allocating it.
    let mut hostile = full.clone();
    let len_at = full.len() - 18 - 4;
    hostile[len_at..len_at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(
        decode::<Image>(&hostile),
        Err(CdrError::Decode(_))
    ));
    // So is a name list claiming 2^32 - 1 strings.
    let mut names = encode(&expected_joint_state()).unwrap();
    let at = 4 + 8 + 4 + 5 + 3;
    names[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(
        decode::<JointState>(&names),
        Err(CdrError::Decode(_))
    ));
    // Invalid UTF-8 in a string.
    let mut utf = encode(&expected_joint_state()).unwrap();
    utf[4 + 8 + 4] = 0xff;
    assert!(decode::<JointState>(&utf).is_err());
    // An image whose pixels are not what its header says.
    let mut img = expected_image();
    img.data.pop();
    assert!(matches!(
        img.check(),
        Err(CdrError::Image { what: "data", .. })
    ));
    img = expected_image();
    img.encoding = "16UC1".into();
    assert!(matches!(
        img.check(),
        Err(CdrError::Image {
            what: "encoding",
            ..
        })
    ));
    img = expected_image();
    img.step = 8;
    assert!(matches!(
        img.check(),
        Err(CdrError::Image { what: "step", .. })
    ));
}

/// Seeded corruptions of rclpy's payloads (bytes flipped, cut, inserted, duplicated) and of
/// rmw_zenoh attachments: every one decodes or is a typed error, never a panic, and a
/// decoded image either checks out and converts to an observation or is refused by name.
#[test]
fn seeded_corruptions_never_panic_a_decoder() {
    use rand_chacha::ChaCha8Rng;
    use rand_chacha::rand_core::{RngCore, SeedableRng};
    use rb2_robot::ros2::camera::observation;
    use rb2_robot::ros2::rmw::Attachment;

    let mut rng = ChaCha8Rng::seed_from_u64(17);
    let seeds = [
        hex("rclpy_joint_state.hex"),
        hex("rclpy_image.hex"),
        hex("rclpy_joint_trajectory.hex"),
        Attachment {
            sequence_number: 3,
            source_timestamp_ns: 4,
            source_gid: [5; 16],
        }
        .encode()
        .to_vec(),
    ];
    let mut decoded = 0;
    for i in 0..6000 {
        let mut bytes = seeds[i % seeds.len()].clone();
        for _ in 0..=(rng.next_u32() % 4) {
            let at = rng.next_u32() as usize % bytes.len().max(1);
            match rng.next_u32() % 4 {
                0 => {
                    if let Some(b) = bytes.get_mut(at) {
                        *b ^= 1 << (rng.next_u32() % 8);
                    }
                }
                1 => bytes.truncate(at),
                2 => bytes.insert(at.min(bytes.len()), rng.next_u32() as u8),
                _ => {
                    let tail = bytes.get(at..).unwrap_or_default().to_vec();
                    bytes.extend(tail);
                }
            }
        }
        decoded += usize::from(decode::<JointState>(&bytes).is_ok());
        decoded += usize::from(decode::<JointTrajectory>(&bytes).is_ok());
        decoded += usize::from(Attachment::decode(&bytes).is_ok());
        if let Ok(img) = decode::<Image>(&bytes) {
            decoded += 1;
            if img.check().is_ok() {
                let _ = observation(&img, 16, 12);
            }
        }
    }
    // The corruptions reach past the decoders' first checks.
    assert!(decoded > 500, "{decoded}");
}
