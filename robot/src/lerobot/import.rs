//! A LeRobot v3.0 root (image features) → an RB2 episode dataset directory that `rb2 train
//! --data` reads.
//!
//! An rb2 export comes back as it went out, but for the f32 rounding of states and actions:
//! its `info.json` `rb2` block and the episodes' `rb2/episode` column restore the dataset
//! facts and each episode's metadata (instance, profile, seed, metric). A lab's own LeRobot
//! demonstrations have neither: their task is `--task`, every episode is taken as a
//! successful expert demonstration (policy `expert`, metric 1) on the protocol's first
//! training instance (LeRobot records no RB2 instance), profile `lerobot` with the BLAKE3 of
//! the source `info.json` as its hash. Only image features are read (a `video` feature needs
//! a video decoder: convert with lerobot first); states of 7 (positions only) get velocities
//! by backward differences at the dataset's fps, which must be the protocol's control rate.

use std::collections::BTreeMap;
use std::fs::{self, File};
use std::path::{Path, PathBuf};

use parquet::file::reader::SerializedFileReader;
use parquet::record::{Field, Row};
use serde::Serialize;
use serde_json::Value;

use super::{CODEBASE_VERSION, IMAGE_KEY, LeRobotError, RB2_EPISODE_COLUMN};
use crate::episode::{
    DOF, DatasetInfo, DatasetWriter, EPISODE_FORMAT_VERSION, Episode, EpisodeMeta,
};
use rb2_protocol::task::{Split, Task};

/// The largest `meta/*.json` read.
const MAX_JSON_BYTES: u64 = 16 << 20;
/// The largest image side accepted.
const MAX_IMAGE_SIDE: u32 = 4096;
/// The most raw frame bytes one episode may hold in memory.
const MAX_EPISODE_BYTES: usize = 2 << 30;
/// The most frames one episode may have (an hour at 30 Hz).
const MAX_EPISODE_FRAMES: usize = 108_000;

/// How to read a dataset that did not come from rb2.
#[derive(Debug, Clone)]
pub struct ImportOptions {
    /// The RB2 task of the episodes (required unless the dataset is an rb2 export).
    pub task: Option<Task>,
    /// The image feature to read.
    pub image_key: String,
}

impl Default for ImportOptions {
    fn default() -> Self {
        ImportOptions {
            task: None,
            image_key: IMAGE_KEY.into(),
        }
    }
}

/// What an import wrote.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ImportSummary {
    pub episodes: u64,
    pub frames: u64,
    /// Whether the dataset carried rb2's own metadata (an rb2 export).
    pub rb2_metadata: bool,
}

fn read_json(path: &Path) -> Result<(Vec<u8>, Value), LeRobotError> {
    let len = fs::metadata(path).map_err(LeRobotError::io(path))?.len();
    if len > MAX_JSON_BYTES {
        return Err(LeRobotError::invalid(
            path,
            format!("{len} bytes, over the {MAX_JSON_BYTES} read"),
        ));
    }
    let bytes = fs::read(path).map_err(LeRobotError::io(path))?;
    let value = serde_json::from_slice(&bytes)
        .map_err(|e| LeRobotError::invalid(path, format!("not JSON: {e}")))?;
    Ok((bytes, value))
}

/// A feature's (dtype, shape) from `info.json`.
fn feature(info: &Value, path: &Path, key: &str) -> Result<(String, Vec<u64>), LeRobotError> {
    let f = info
        .get("features")
        .and_then(|f| f.get(key))
        .ok_or_else(|| LeRobotError::invalid(path, format!("no feature {key:?}")))?;
    let dtype = f
        .get("dtype")
        .and_then(Value::as_str)
        .ok_or_else(|| LeRobotError::invalid(path, format!("feature {key:?} has no dtype")))?;
    let shape = f
        .get("shape")
        .and_then(Value::as_array)
        .map(|s| s.iter().filter_map(Value::as_u64).collect::<Vec<_>>())
        .ok_or_else(|| LeRobotError::invalid(path, format!("feature {key:?} has no shape")))?;
    Ok((dtype.to_owned(), shape))
}

/// The Parquet files under `dir` (`chunk-*/file-*.parquet`), in path order.
fn parquet_files(dir: &Path) -> Result<Vec<PathBuf>, LeRobotError> {
    let mut out = Vec::new();
    let mut chunks: Vec<PathBuf> = fs::read_dir(dir)
        .map_err(LeRobotError::io(dir))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    chunks.sort();
    for c in chunks {
        let mut files: Vec<PathBuf> = fs::read_dir(&c)
            .map_err(LeRobotError::io(&c))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "parquet"))
            .collect();
        files.sort();
        out.extend(files);
    }
    Ok(out)
}

fn rows(path: &Path) -> Result<impl Iterator<Item = Result<Row, LeRobotError>>, LeRobotError> {
    let file = File::open(path).map_err(LeRobotError::io(path))?;
    let reader = SerializedFileReader::new(file)?;
    let iter = reader.into_iter();
    Ok(iter.map(|r| r.map_err(LeRobotError::from)))
}

/// A row's columns by name.
fn columns(row: &Row) -> BTreeMap<&str, &Field> {
    row.get_column_iter()
        .map(|(k, v)| (k.as_str(), v))
        .collect()
}

fn int(cols: &BTreeMap<&str, &Field>, key: &str, path: &Path) -> Result<i64, LeRobotError> {
    match cols.get(key) {
        Some(Field::Long(v)) => Ok(*v),
        Some(Field::Int(v)) => Ok(i64::from(*v)),
        Some(Field::UInt(v)) => Ok(i64::from(*v)),
        other => Err(LeRobotError::invalid(
            path,
            format!("column {key:?} is {other:?}, not an integer"),
        )),
    }
}

fn floats(
    cols: &BTreeMap<&str, &Field>,
    key: &str,
    width: usize,
    path: &Path,
) -> Result<Vec<f64>, LeRobotError> {
    let Some(Field::ListInternal(list)) = cols.get(key) else {
        return Err(LeRobotError::invalid(
            path,
            format!("column {key:?} is not a list"),
        ));
    };
    let out = list
        .elements()
        .iter()
        .map(|f| match f {
            Field::Float(x) => Ok(f64::from(*x)),
            Field::Double(x) => Ok(*x),
            other => Err(LeRobotError::invalid(
                path,
                format!("column {key:?} holds {other:?}, not floats"),
            )),
        })
        .collect::<Result<Vec<_>, _>>()?;
    if out.len() != width {
        return Err(LeRobotError::invalid(
            path,
            format!("column {key:?} has {} values, not {width}", out.len()),
        ));
    }
    Ok(out)
}

/// Decodes one PNG to RGB8 of exactly `width × height`.
fn decode_png(bytes: &[u8], width: u32, height: u32) -> Result<Vec<u8>, LeRobotError> {
    let err = |e: png::DecodingError| LeRobotError::Image(e.to_string());
    let mut dec = png::Decoder::new(std::io::Cursor::new(bytes));
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = dec.read_info().map_err(err)?;
    let (w, h) = (reader.info().width, reader.info().height);
    if (w, h) != (width, height) {
        return Err(LeRobotError::Image(format!(
            "a {w}x{h} image where the features say {width}x{height}"
        )));
    }
    let size = reader
        .output_buffer_size()
        .ok_or_else(|| LeRobotError::Image("image too large".into()))?;
    let mut buf = vec![0; size];
    let out = reader.next_frame(&mut buf).map_err(err)?;
    buf.truncate(out.buffer_size());
    let px = (w * h) as usize;
    let rgb = match out.color_type {
        png::ColorType::Rgb => buf,
        png::ColorType::Rgba => buf
            .chunks_exact(4)
            .flat_map(|p| p.iter().take(3).copied())
            .collect(),
        png::ColorType::Grayscale => buf.iter().flat_map(|&g| [g, g, g]).collect(),
        png::ColorType::GrayscaleAlpha => buf
            .chunks_exact(2)
            .flat_map(|p| {
                let g = p.first().copied().unwrap_or(0);
                [g, g, g]
            })
            .collect(),
        png::ColorType::Indexed => {
            return Err(LeRobotError::Image(
                "an indexed PNG was not expanded".into(),
            ));
        }
    };
    if rgb.len() != px * 3 {
        return Err(LeRobotError::Image(format!(
            "{} RGB bytes for a {w}x{h} image",
            rgb.len()
        )));
    }
    Ok(rgb)
}

/// One episode being read: frames in order.
struct Partial {
    source_index: i64,
    state: Vec<Vec<f64>>,
    action: Vec<[f64; DOF]>,
    frames: Vec<u8>,
}

/// Reads the LeRobot v3.0 dataset at `root` into a new RB2 episode dataset at `out`.
pub fn import(
    root: &Path,
    out: &Path,
    opts: &ImportOptions,
) -> Result<ImportSummary, LeRobotError> {
    let info_path = root.join("meta/info.json");
    let (info_bytes, info) = read_json(&info_path)?;
    let version = info
        .get("codebase_version")
        .and_then(Value::as_str)
        .unwrap_or("");
    if !version.starts_with("v3.") {
        return Err(LeRobotError::invalid(
            &info_path,
            format!("codebase_version {version:?}: only {CODEBASE_VERSION} datasets are read"),
        ));
    }
    let fps = info
        .get("fps")
        .and_then(Value::as_u64)
        .and_then(|f| u32::try_from(f).ok())
        .filter(|&f| f > 0)
        .ok_or_else(|| LeRobotError::invalid(&info_path, "no positive integer fps"))?;
    let (_, state_shape) = feature(&info, &info_path, "observation.state")?;
    let state_dim = match state_shape.as_slice() {
        [14] => 2 * DOF,
        [7] => DOF,
        s => {
            return Err(LeRobotError::invalid(
                &info_path,
                format!(
                    "observation.state has shape {s:?}: rb2 reads 14 (joint positions and velocities) or 7 (positions)"
                ),
            ));
        }
    };
    let (_, action_shape) = feature(&info, &info_path, "action")?;
    if action_shape != [DOF as u64] {
        return Err(LeRobotError::invalid(
            &info_path,
            format!("action has shape {action_shape:?}: rb2's Franka takes 7 joint targets"),
        ));
    }
    let (image_dtype, image_shape) = feature(&info, &info_path, &opts.image_key)?;
    if image_dtype != "image" {
        return Err(LeRobotError::invalid(
            &info_path,
            format!(
                "{} is a {image_dtype:?} feature: rb2 reads image features only (convert videos to images with lerobot first)",
                opts.image_key
            ),
        ));
    }
    let (height, width) = match image_shape.as_slice() {
        [h, w, 3] => (
            u32::try_from(*h).unwrap_or(u32::MAX),
            u32::try_from(*w).unwrap_or(u32::MAX),
        ),
        s => {
            return Err(LeRobotError::invalid(
                &info_path,
                format!("{} has shape {s:?}, not [height, width, 3]", opts.image_key),
            ));
        }
    };
    if height == 0 || width == 0 || height > MAX_IMAGE_SIDE || width > MAX_IMAGE_SIDE {
        return Err(LeRobotError::invalid(
            &info_path,
            format!("{width}x{height} images: sides must be 1..={MAX_IMAGE_SIDE}"),
        ));
    }
    let frame_len = height as usize * width as usize * 3;

    // rb2's own facts, if this is an rb2 export.
    let rb2_info: Option<DatasetInfo> = match info.get("rb2") {
        Some(v) => Some(
            serde_json::from_value(v.clone())
                .map_err(|e| LeRobotError::invalid(&info_path, format!("its rb2 block: {e}")))?,
        ),
        None => None,
    };
    let task = match (&rb2_info, opts.task) {
        (Some(i), Some(t)) if i.task != t => {
            return Err(LeRobotError::invalid(
                &info_path,
                format!("an rb2 export of {}, imported as {t}", i.task),
            ));
        }
        (Some(i), _) => i.task,
        (None, Some(t)) => t,
        (None, None) => {
            return Err(LeRobotError::invalid(
                &info_path,
                "not an rb2 export: name the episodes' RB2 task (--task)",
            ));
        }
    };
    let hz = task.protocol().control_hz;
    if fps != hz {
        return Err(LeRobotError::invalid(
            &info_path,
            format!("recorded at {fps} fps; the {task} protocol's policies run at {hz} Hz"),
        ));
    }
    let profile_hash = blake3::hash(&info_bytes).to_hex().to_string();
    let dataset_info = match rb2_info.clone() {
        Some(i) => {
            if (i.image_height, i.image_width) != (height, width) {
                return Err(LeRobotError::invalid(
                    &info_path,
                    "its rb2 block's image size differs from its features'",
                ));
            }
            i
        }
        None => {
            let mut i = DatasetInfo::new(task, "lerobot", &profile_hash, (height, width));
            i.fps = fps;
            if let Some(r) = info.get("robot_type").and_then(Value::as_str) {
                i.robot = r.to_owned();
            }
            i
        }
    };

    // Per-episode rows: length and (for an rb2 export) the RB2 metadata.
    let mut lengths: BTreeMap<i64, i64> = BTreeMap::new();
    let mut metas: BTreeMap<i64, EpisodeMeta> = BTreeMap::new();
    for path in parquet_files(&root.join("meta/episodes"))? {
        for row in rows(&path)? {
            let row = row?;
            let cols = columns(&row);
            let index = int(&cols, "episode_index", &path)?;
            lengths.insert(index, int(&cols, "length", &path)?);
            if rb2_info.is_some()
                && let Some(Field::Str(json)) = cols.get(RB2_EPISODE_COLUMN)
            {
                let meta: EpisodeMeta = serde_json::from_str(json).map_err(|e| {
                    LeRobotError::invalid(&path, format!("episode {index}'s rb2 metadata: {e}"))
                })?;
                metas.insert(index, meta);
            }
        }
    }

    let mut writer = DatasetWriter::create(out, dataset_info)?;
    let mut summary = ImportSummary {
        episodes: 0,
        frames: 0,
        rb2_metadata: rb2_info.is_some(),
    };
    let mut current: Option<Partial> = None;
    let mut finish = |p: Partial, summary: &mut ImportSummary| -> Result<(), LeRobotError> {
        let index = u32::try_from(summary.episodes).unwrap_or(u32::MAX);
        if let Some(&len) = lengths.get(&p.source_index)
            && usize::try_from(len).ok() != Some(p.state.len())
        {
            return Err(LeRobotError::invalid(
                root,
                format!(
                    "episode {} has {} frames but meta/episodes says {len}",
                    p.source_index,
                    p.state.len()
                ),
            ));
        }
        let n = p.state.len();
        let mut joint_pos = Vec::with_capacity(n);
        let mut joint_vel = Vec::with_capacity(n);
        for (t, s) in p.state.iter().enumerate() {
            let at = |row: &[f64], j: usize| row.get(j).copied().unwrap_or(0.0);
            let pos: [f64; DOF] = std::array::from_fn(|j| at(s, j));
            let prev = t.checked_sub(1).and_then(|u| p.state.get(u));
            let vel: [f64; DOF] = std::array::from_fn(|j| match prev {
                _ if state_dim == 2 * DOF => at(s, DOF + j),
                Some(prev) => (at(s, j) - at(prev, j)) * f64::from(fps),
                None => 0.0,
            });
            joint_pos.push(pos);
            joint_vel.push(vel);
        }
        let mut actions = p.action;
        actions.truncate(n.saturating_sub(1));
        let meta = match metas.get(&p.source_index) {
            Some(m) => EpisodeMeta {
                episode_index: index,
                ..m.clone()
            },
            None => EpisodeMeta {
                format_version: EPISODE_FORMAT_VERSION,
                episode_index: index,
                task,
                instance: task
                    .protocol()
                    .instances(Split::Train, 1)
                    .into_iter()
                    .next()
                    .ok_or_else(|| {
                        LeRobotError::Schema("a task with no training instance".into())
                    })?,
                profile: "lerobot".into(),
                profile_hash: profile_hash.clone(),
                seed: 0,
                policy: "expert".into(),
                fps,
                metric: 1.0,
                success: true,
            },
        };
        let ep = Episode {
            meta,
            joint_pos,
            joint_vel,
            actions,
            height,
            width,
            frames: p.frames,
        };
        writer.append(&ep)?;
        summary.episodes += 1;
        summary.frames += n as u64;
        Ok(())
    };
    let mut seen: std::collections::BTreeSet<i64> = Default::default();
    for path in parquet_files(&root.join("data"))? {
        for row in rows(&path)? {
            let row = row?;
            let cols = columns(&row);
            let ep = int(&cols, "episode_index", &path)?;
            let frame = int(&cols, "frame_index", &path)?;
            if current.as_ref().is_some_and(|c| c.source_index != ep)
                && let Some(done) = current.take()
            {
                finish(done, &mut summary)?;
            }
            let p = match current.as_mut() {
                Some(p) => p,
                None => {
                    if !seen.insert(ep) {
                        return Err(LeRobotError::invalid(
                            &path,
                            format!("episode {ep}'s frames are not contiguous"),
                        ));
                    }
                    current.insert(Partial {
                        source_index: ep,
                        state: Vec::new(),
                        action: Vec::new(),
                        frames: Vec::new(),
                    })
                }
            };
            if usize::try_from(frame).ok() != Some(p.state.len()) {
                return Err(LeRobotError::invalid(
                    &path,
                    format!(
                        "episode {ep}: frame_index {frame} where {} was next",
                        p.state.len()
                    ),
                ));
            }
            if p.state.len() >= MAX_EPISODE_FRAMES || p.frames.len() + frame_len > MAX_EPISODE_BYTES
            {
                return Err(LeRobotError::invalid(
                    &path,
                    format!("episode {ep} is longer than rb2 reads into memory"),
                ));
            }
            p.state
                .push(floats(&cols, "observation.state", state_dim, &path)?);
            let a = floats(&cols, "action", DOF, &path)?;
            let mut action = [0.0; DOF];
            for (o, x) in action.iter_mut().zip(a) {
                *o = x;
            }
            p.action.push(action);
            let bytes = match cols.get(opts.image_key.as_str()) {
                Some(Field::Group(img)) => img
                    .get_column_iter()
                    .find(|(k, _)| k.as_str() == "bytes")
                    .and_then(|(_, f)| match f {
                        Field::Bytes(b) => Some(b.data().to_vec()),
                        _ => None,
                    }),
                _ => None,
            }
            .ok_or_else(|| {
                LeRobotError::invalid(
                    &path,
                    format!(
                        "episode {ep} frame {frame}: {} has no embedded image bytes",
                        opts.image_key
                    ),
                )
            })?;
            let rgb = decode_png(&bytes, width, height).map_err(|e| {
                LeRobotError::invalid(&path, format!("episode {ep} frame {frame}: {e}"))
            })?;
            p.frames.extend_from_slice(&rgb);
        }
    }
    if let Some(done) = current.take() {
        finish(done, &mut summary)?;
    }
    if summary.episodes as usize != lengths.len() {
        return Err(LeRobotError::invalid(
            root,
            format!(
                "meta/episodes lists {} episodes, data has {}",
                lengths.len(),
                summary.episodes
            ),
        ));
    }
    Ok(summary)
}
