//! A ROS 2 camera frame as a policy observation: the `sensor_msgs/Image` pixels (`rgb8`,
//! `bgr8`, `mono8`, rows padded to `step`) as RGB, resized to the observation size by area
//! averaging, the way RB2 shrinks its camera frames to 120×160 (OpenCV's `INTER_AREA`).
//!
//! Each output pixel is the mean of the source area it covers, every source pixel weighted
//! by the fraction of it inside that area (so a 640×480 frame becomes exact 4×4 block means);
//! the weights are separable, one list per output column and per output row.

use super::msg::{CdrError, Image as RosImage};
use crate::render::{Image, MAX_SIDE};

/// `msg` as an RGB image of `width`×`height` (area-averaged from the source).
pub fn observation(msg: &RosImage, width: u32, height: u32) -> Result<Image, CdrError> {
    let channels = msg.check()?;
    let bad = |what, why: String| Err(CdrError::Image { what, why });
    if msg.width == 0 || msg.height == 0 {
        return bad(
            "size",
            format!("{}x{} has no pixels", msg.width, msg.height),
        );
    }
    // Bounded work per frame: a larger frame is no camera a policy was trained on.
    if msg.width > MAX_SIDE || msg.height > MAX_SIDE {
        return bad(
            "size",
            format!(
                "{}x{} is larger than {MAX_SIDE} on a side",
                msg.width, msg.height
            ),
        );
    }
    if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
        return bad(
            "output size",
            format!("{width}x{height} is not within 1..={MAX_SIDE}"),
        );
    }
    let cols = weights(msg.width, width);
    let rows = weights(msg.height, height);
    let step = msg.step as usize;
    // The pixel format is read once per frame, not per pixel.
    let to_rgb: fn(&[u8]) -> [f64; 3] = match msg.encoding.as_str() {
        "bgr8" => |p| match p {
            [b, g, r] => [f64::from(*r), f64::from(*g), f64::from(*b)],
            _ => [0.0; 3],
        },
        "mono8" => |p| match p {
            [v] => [f64::from(*v); 3],
            _ => [0.0; 3],
        },
        _ => |p| match p {
            [r, g, b] => [f64::from(*r), f64::from(*g), f64::from(*b)],
            _ => [0.0; 3],
        },
    };
    let rgb_of = |x: usize, y: usize| -> [f64; 3] {
        let at = y * step + x * channels;
        msg.data.get(at..at + channels).map_or([0.0; 3], to_rgb)
    };
    let mut rgb = Vec::with_capacity(width as usize * height as usize * 3);
    for row in &rows {
        for col in &cols {
            let mut sum = [0.0f64; 3];
            for &(y, wy) in row {
                for &(x, wx) in col {
                    let p = rgb_of(x, y);
                    for (s, v) in sum.iter_mut().zip(p) {
                        *s += wy * wx * v;
                    }
                }
            }
            rgb.extend(sum.map(|v| v.round().clamp(0.0, 255.0) as u8));
        }
    }
    Ok(Image { width, height, rgb })
}

/// For each of `to` output cells along an axis of `from` source pixels: the source pixels
/// it overlaps and the share of the cell each covers (the shares of a cell sum to 1).
fn weights(from: u32, to: u32) -> Vec<Vec<(usize, f64)>> {
    let scale = f64::from(from) / f64::from(to);
    (0..to)
        .map(|i| {
            let (start, end) = (f64::from(i) * scale, f64::from(i + 1) * scale);
            let first = start.floor() as u32;
            let last = (end.ceil() as u32).min(from);
            (first..last)
                .filter_map(|p| {
                    let overlap = (end.min(f64::from(p + 1)) - start.max(f64::from(p))).max(0.0);
                    (overlap > 0.0).then_some((p as usize, overlap / scale))
                })
                .collect()
        })
        .collect()
}
