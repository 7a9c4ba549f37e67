//! rmw_zenoh's wire conventions against sources other than rb2: the type hashes rosidl wrote
//! into the PyPI Jazzy wheels, Python Zenoh's serialization of the attachment
//! (`golden/ros2/make_rmw.py`), and rmw_zenoh's key layout
//! `<domain>/<topic>/<pkg>::msg::dds_::<Type>_/<hash>`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::disallowed_methods)] // fixtures

use rb2_robot::ros2::rmw::{
    ATTACHMENT_LEN, Attachment, IMAGE, JOINT_STATE, JOINT_TRAJECTORY, KeyMapping, RmwError,
};

fn golden(name: &str) -> String {
    let path = format!("{}/tests/golden/ros2/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn hex(name: &str) -> Vec<u8> {
    hex::decode(golden(name).trim()).expect("hex")
}

#[test]
fn the_type_hashes_are_the_wheels_own() {
    let file = golden("type_hashes.txt");
    let wheels: Vec<(&str, &str)> = file
        .lines()
        .map(|l| l.split_once(' ').expect("name hash"))
        .collect();
    let ours: Vec<(String, &str)> = [JOINT_STATE, IMAGE, JOINT_TRAJECTORY]
        .iter()
        .map(|t| (t.ros_name(), t.hash))
        .collect();
    assert_eq!(wheels.len(), ours.len());
    for ((wn, wh), (on, oh)) in wheels.iter().zip(&ours) {
        assert_eq!((*wn, *wh), (on.as_str(), *oh));
    }
}

/// The cases of `make_rmw.py`'s `ATTACHMENTS`.
const ATTACHMENTS: [(&str, i64, i64, [u8; 16]); 3] = [
    (
        "first",
        1,
        1_766_000_000_123_456_789,
        [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15],
    ),
    ("negative", -5, -1, [0xFF; 16]),
    (
        "large",
        i64::MAX,
        (1 << 62) + 7,
        [
            0xF0, 0xF1, 0xF2, 0xF3, 0xF4, 0xF5, 0xF6, 0xF7, 0xF8, 0xF9, 0xFA, 0xFB, 0xFC, 0xFD,
            0xFE, 0xFF,
        ],
    ),
];

#[test]
fn attachments_match_python_zenohs_serialization_both_ways() {
    for (case, seq, ts, gid) in ATTACHMENTS {
        let bytes = hex(&format!("attachment_{case}.hex"));
        assert_eq!(bytes.len(), ATTACHMENT_LEN, "{case}");
        let want = Attachment {
            sequence_number: seq,
            source_timestamp_ns: ts,
            source_gid: gid,
        };
        assert_eq!(Attachment::decode(&bytes), Ok(want), "{case}");
        assert_eq!(want.encode().as_slice(), bytes.as_slice(), "{case}");
    }
}

#[test]
fn a_malformed_attachment_is_a_typed_error_and_trailing_bytes_are_ignored() {
    let good = hex("attachment_first.hex");
    for cut in [0, 7, 15, 16, 17, 32] {
        let short = good.get(..cut).expect("prefix");
        assert!(
            matches!(Attachment::decode(short), Err(RmwError::Attachment { len, .. }) if len == cut),
            "{cut} bytes"
        );
    }
    let mut wrong_len = good.clone();
    if let Some(b) = wrong_len.get_mut(16) {
        *b = 15;
    }
    let err = Attachment::decode(&wrong_len).unwrap_err();
    assert!(err.to_string().contains("not 16"), "{err}");
    let mut longer = good.clone();
    longer.extend_from_slice(b"later field");
    assert_eq!(Attachment::decode(&longer), Attachment::decode(&good));
}

#[test]
fn keys_follow_rmw_zenoh_and_the_bridge() {
    let rmw = KeyMapping::RmwZenoh { domain: 0 };
    assert_eq!(
        rmw.publish_key("/fr3_arm_controller/joint_trajectory", &JOINT_TRAJECTORY)
            .unwrap(),
        "0/fr3_arm_controller/joint_trajectory/trajectory_msgs::msg::dds_::JointTrajectory_/\
         RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e"
    );
    assert_eq!(
        KeyMapping::RmwZenoh { domain: 42 }
            .subscribe_key("joint_states", &JOINT_STATE)
            .unwrap(),
        "42/joint_states/sensor_msgs::msg::dds_::JointState_/*"
    );
    assert!(rmw.has_attachment());
    let bridge = KeyMapping::Bridge;
    assert_eq!(
        bridge
            .publish_key("/camera/color/image_raw", &IMAGE)
            .unwrap(),
        "camera/color/image_raw"
    );
    assert_eq!(
        bridge.subscribe_key("/joint_states", &JOINT_STATE).unwrap(),
        "joint_states"
    );
    assert!(!bridge.has_attachment());
}

#[test]
fn a_topic_that_is_not_a_plain_ros_name_never_reaches_a_key() {
    for bad in [
        "", "/", "//a", "a//b", "a/", "/a/*", "a/**", "$*", "1a", "a/2b", "a b", "a-b", "~/a",
        "a/{b}",
    ] {
        for mapping in [KeyMapping::RmwZenoh { domain: 0 }, KeyMapping::Bridge] {
            let err = mapping.publish_key(bad, &JOINT_STATE).unwrap_err();
            assert!(
                matches!(&err, RmwError::Topic { topic, .. } if topic == bad),
                "{bad:?}: {err}"
            );
        }
    }
}
