//! A ROS 2 camera frame as the policy's observation: area averaging checked against values
//! worked out by hand from its definition (each output pixel the mean of the source area it
//! covers), the pixel formats, row padding and bad frames.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::disallowed_methods)] // fixtures

use rb2_robot::ros2::camera::observation;
use rb2_robot::ros2::msg::{CdrError, Header, Image};

fn frame(
    width: u32,
    height: u32,
    encoding: &str,
    pad: u32,
    px: impl Fn(u32, u32) -> Vec<u8>,
) -> Image {
    let channels = if encoding == "mono8" { 1 } else { 3 };
    let step = width * channels + pad;
    let mut data = Vec::new();
    for y in 0..height {
        for x in 0..width {
            data.extend(px(x, y));
        }
        data.extend(std::iter::repeat_n(0xEE, pad as usize));
    }
    Image {
        header: Header::default(),
        height,
        width,
        encoding: encoding.into(),
        is_bigendian: 0,
        step,
        data,
    }
}

#[test]
fn a_640x480_frame_becomes_exact_4x4_block_means() {
    let value = |x: u32, y: u32| vec![(x * 7 + y * 3) as u8, (x ^ y) as u8, (x * y % 251) as u8];
    let src = frame(640, 480, "rgb8", 0, value);
    let out = observation(&src, 160, 120).unwrap();
    assert_eq!(
        (out.width, out.height, out.rgb.len()),
        (160, 120, 160 * 120 * 3)
    );
    for (oy, ox) in [(0, 0), (0, 159), (119, 0), (57, 83), (119, 159)] {
        for c in 0..3 {
            let mut sum = 0u32;
            for y in oy * 4..oy * 4 + 4 {
                for x in ox * 4..ox * 4 + 4 {
                    sum += u32::from(value(x, y)[c]);
                }
            }
            let want = ((sum + 8) / 16) as u8; // the mean, rounded half up
            assert_eq!(
                out.pixel(ox, oy).unwrap()[c],
                want,
                "({ox}, {oy}) channel {c}"
            );
        }
    }
}

#[test]
fn a_non_integer_ratio_weighs_each_source_pixel_by_its_covered_share() {
    // 3 → 2 columns: out0 = (p0 + p1/2) / 1.5, out1 = (p1/2 + p2) / 1.5.
    let row = [0u8, 90, 180];
    let src = frame(3, 1, "rgb8", 0, |x, _| vec![row[x as usize]; 3]);
    let out = observation(&src, 2, 1).unwrap();
    assert_eq!(out.pixel(0, 0), Some([30; 3]));
    assert_eq!(out.pixel(1, 0), Some([150; 3]));
    // A constant frame stays constant at any ratio.
    let flat = frame(7, 5, "rgb8", 0, |_, _| vec![10, 20, 30]);
    let out = observation(&flat, 3, 4).unwrap();
    assert!(out.rgb.chunks(3).all(|p| p == [10, 20, 30]));
}

#[test]
fn bgr_mono_and_padded_rows_read_as_rgb() {
    let bgr = frame(2, 2, "bgr8", 5, |x, y| vec![1 + x as u8, 2 + y as u8, 3]);
    let out = observation(&bgr, 2, 2).unwrap();
    assert_eq!(out.pixel(1, 1), Some([3, 3, 2]));
    let mono = frame(4, 2, "mono8", 3, |x, _| vec![x as u8 * 10]);
    let out = observation(&mono, 2, 1).unwrap();
    assert_eq!(out.pixel(0, 0), Some([5; 3]));
    assert_eq!(out.pixel(1, 0), Some([25; 3]));
}

#[test]
fn frames_that_do_not_add_up_are_typed_errors() {
    let good = frame(4, 4, "rgb8", 0, |_, _| vec![0, 0, 0]);
    let mut yuv = good.clone();
    yuv.encoding = "yuv422".into();
    let mut short = good.clone();
    short.data.pop();
    let mut empty = good.clone();
    (empty.width, empty.height, empty.step, empty.data) = (0, 0, 0, Vec::new());
    let wide = frame(5000, 1, "mono8", 0, |_, _| vec![0]);
    for (img, what) in [
        (&yuv, "encoding"),
        (&short, "data"),
        (&empty, "size"),
        (&wide, "size"),
    ] {
        let err = observation(img, 160, 120).unwrap_err();
        assert!(
            matches!(&err, CdrError::Image { what: w, .. } if *w == what),
            "{err}"
        );
    }
    for (w, h) in [(0, 120), (160, 0), (5000, 10)] {
        assert!(matches!(
            observation(&good, w, h),
            Err(CdrError::Image {
                what: "output size",
                ..
            })
        ));
    }
}
