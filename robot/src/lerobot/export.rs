//! An RB2 episode dataset directory → a LeRobot v3.0 root (module docs of `lerobot`).

use std::fs;
use std::path::Path;

use serde::Serialize;
use serde_json::{Value, json};

use super::stats::{FeatureStats, ImageAcc, VectorAcc, episode_columns};
use super::table::{Column, TableWriter};
use super::{
    CHUNKS_SIZE, CODEBASE_VERSION, DATA_FILE_MB, IMAGE_KEY, LeRobotError, RB2_EPISODE_COLUMN,
    chunk_file,
};
use crate::episode::{DOF, DatasetWriter, Episode, read_dataset_index};

/// What an export wrote.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ExportSummary {
    pub episodes: u64,
    pub frames: u64,
    pub data_files: u64,
    pub bytes: u64,
}

/// The frame features in the order of the data files' columns, with their dtypes.
const SCALARS: [(&str, &str); 5] = [
    ("timestamp", "float32"),
    ("frame_index", "int64"),
    ("episode_index", "int64"),
    ("index", "int64"),
    ("task_index", "int64"),
];

/// Per-episode accumulators of every feature's values.
struct Accs {
    state: VectorAcc,
    action: VectorAcc,
    image: ImageAcc,
    scalars: Vec<VectorAcc>,
}

impl Accs {
    fn new() -> Accs {
        Accs {
            state: VectorAcc::new(2 * DOF, false),
            action: VectorAcc::new(DOF, false),
            image: ImageAcc::default(),
            scalars: SCALARS
                .iter()
                .map(|(_, d)| VectorAcc::new(1, *d == "int64"))
                .collect(),
        }
    }

    fn extend(&mut self, other: &Accs) {
        self.state.extend(&other.state);
        self.action.extend(&other.action);
        self.image.extend(&other.image);
        for (a, b) in self.scalars.iter_mut().zip(&other.scalars) {
            a.extend(b);
        }
    }

    /// (feature name, statistics) in `info.json`'s feature order.
    fn stats(&self) -> Vec<(&'static str, FeatureStats)> {
        let mut out = vec![
            ("observation.state", self.state.stats()),
            ("action", self.action.stats()),
            (IMAGE_KEY, self.image.stats()),
        ];
        for ((name, _), acc) in SCALARS.iter().zip(&self.scalars) {
            out.push((name, acc.stats()));
        }
        out
    }
}

fn png(rgb: &[u8], width: u32, height: u32) -> Result<Vec<u8>, LeRobotError> {
    let mut out = Vec::new();
    let err = |e: png::EncodingError| LeRobotError::Image(e.to_string());
    let mut enc = png::Encoder::new(&mut out, width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(err)?;
    w.write_image_data(rgb).map_err(err)?;
    w.finish().map_err(err)?;
    Ok(out)
}

/// One episode's frame columns (one row group of a data file), accumulating its statistics.
fn frame_columns(
    ep: &Episode,
    episode_index: u64,
    first_index: u64,
    task_index: i64,
    fps: u32,
    acc: &mut Accs,
) -> Result<Vec<Column>, LeRobotError> {
    let n = ep.joint_pos.len();
    let mut state = Vec::with_capacity(n * 2 * DOF);
    let mut action = Vec::with_capacity(n * DOF);
    let mut images = Vec::with_capacity(n);
    let mut paths = Vec::with_capacity(n);
    let mut scalars: [Vec<f64>; 5] = Default::default();
    for t in 0..n {
        let row: Vec<f32> = ep.joint_pos[t]
            .iter()
            .chain(&ep.joint_vel[t])
            .map(|&x| x as f32)
            .collect();
        acc.state
            .push(&row.iter().map(|&x| f64::from(x)).collect::<Vec<_>>());
        state.extend_from_slice(&row);
        // The final observation has no action of its own: it repeats the last one (none at
        // all for an episode of one observation: zeros).
        let a = ep
            .actions
            .get(t)
            .or(ep.actions.last())
            .copied()
            .unwrap_or([0.0; DOF]);
        let a: Vec<f32> = a.iter().map(|&x| x as f32).collect();
        acc.action
            .push(&a.iter().map(|&x| f64::from(x)).collect::<Vec<_>>());
        action.extend_from_slice(&a);
        let frame = ep
            .frame(t)
            .ok_or_else(|| LeRobotError::Schema(format!("episode has no frame {t}")))?;
        acc.image.push(frame);
        images.push(png(frame, ep.width, ep.height)?);
        paths.push(format!("frame-{t:06}.png"));
        let ts = (t as f64 / f64::from(fps)) as f32;
        let values = [
            f64::from(ts),
            t as f64,
            episode_index as f64,
            (first_index + t as u64) as f64,
            task_index as f64,
        ];
        for ((v, a), x) in scalars.iter_mut().zip(acc.scalars.iter_mut()).zip(values) {
            v.push(x);
            a.push(&[x]);
        }
    }
    let [ts, frame_index, ep_index, index, task] = scalars;
    let ints = |v: Vec<f64>| v.into_iter().map(|x| x as i64).collect::<Vec<_>>();
    Ok(vec![
        Column::list_f32("observation.state", 2 * DOF, state)?,
        Column::list_f32("action", DOF, action)?,
        Column::image(IMAGE_KEY, images, paths)?,
        Column::float32("timestamp", ts.into_iter().map(|x| x as f32).collect())?,
        Column::int64("frame_index", ints(frame_index))?,
        Column::int64("episode_index", ints(ep_index))?,
        Column::int64("index", ints(index))?,
        Column::int64("task_index", ints(task))?,
    ])
}

/// HF `datasets`' features of the data files (their `huggingface` metadata), so a reader
/// without lerobot's feature list still gets fixed-size lists and images.
fn hf_features() -> Value {
    let list = |n: usize| json!({"feature": {"dtype": "float32", "_type": "Value"}, "length": n, "_type": "List"});
    let mut f = serde_json::Map::new();
    f.insert("observation.state".into(), list(2 * DOF));
    f.insert("action".into(), list(DOF));
    f.insert(IMAGE_KEY.into(), json!({"_type": "Image"}));
    for (name, dtype) in SCALARS {
        f.insert(name.into(), json!({"dtype": dtype, "_type": "Value"}));
    }
    json!({"info": {"features": f}})
}

/// pandas' metadata for `meta/tasks.parquet`: the task strings are the frame's index,
/// which lerobot reads back as `tasks.iloc[task_index].name`.
fn pandas_tasks_metadata() -> Value {
    json!({
        "index_columns": ["__index_level_0__"],
        "column_indexes": [{"name": null, "field_name": null, "pandas_type": "unicode",
                            "numpy_type": "object", "metadata": {"encoding": "UTF-8"}}],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64",
             "numpy_type": "int64", "metadata": null},
            {"name": null, "field_name": "__index_level_0__", "pandas_type": "unicode",
             "numpy_type": "object", "metadata": null}
        ],
        "creator": {"library": "rb2", "version": env!("CARGO_PKG_VERSION")},
        "pandas_version": "2.2.0"
    })
}

/// Writes the LeRobot v3.0 dataset of the RB2 episode dataset `src` under `out` (which
/// must not exist yet, or be empty).
pub fn export(src: &Path, out: &Path) -> Result<ExportSummary, LeRobotError> {
    let (info, metas) = read_dataset_index(src)?;
    if out.exists()
        && fs::read_dir(out)
            .map_err(LeRobotError::io(out))?
            .next()
            .is_some()
    {
        return Err(LeRobotError::invalid(
            out,
            "exists and is not empty; a LeRobot export needs a fresh directory",
        ));
    }
    let task_string = info.task.name().to_owned();
    let task_index = 0i64;
    let (w, h) = (info.image_width, info.image_height);

    let mut totals = Accs::new();
    let mut ep_stats: Vec<Vec<(&'static str, FeatureStats)>> = Vec::new();
    let mut ep_rows: Vec<(u64, u64, u64, u64, u64)> = Vec::new(); // (len, chunk, file, from, to)
    let mut ep_json: Vec<String> = Vec::new();
    let (mut chunk, mut file) = (0u64, 0u64);
    let mut writer: Option<TableWriter> = None;
    let mut frames = 0u64;
    let mut data_files = 0u64;
    let mut bytes = 0u64;
    for (i, meta) in metas.iter().enumerate() {
        let ep = Episode::read(&DatasetWriter::episode_path(src, meta.episode_index))?;
        if ep.meta != *meta {
            return Err(LeRobotError::invalid(
                src,
                format!("episode {} differs from its line in episodes.jsonl", i),
            ));
        }
        if (ep.width, ep.height) != (w, h) {
            return Err(LeRobotError::invalid(
                src,
                format!(
                    "episode {i} images are {}x{}, not {w}x{h}",
                    ep.width, ep.height
                ),
            ));
        }
        let mut acc = Accs::new();
        let cols = frame_columns(&ep, i as u64, frames, task_index, info.fps, &mut acc)?;
        let w = match writer.as_mut() {
            Some(w) => w,
            None => {
                let path = out.join(chunk_file("data", chunk, file));
                data_files += 1;
                writer.insert(TableWriter::create(
                    &path,
                    &cols,
                    vec![("huggingface".into(), hf_features().to_string())],
                )?)
            }
        };
        w.write(cols)?;
        let n = ep.joint_pos.len() as u64;
        ep_rows.push((n, chunk, file, frames, frames + n));
        frames += n;
        ep_json.push(
            serde_json::to_string(&ep.meta).map_err(|e| LeRobotError::Schema(e.to_string()))?,
        );
        totals.extend(&acc);
        ep_stats.push(acc.stats());
        if w.bytes_written() as u64 >= DATA_FILE_MB * 1024 * 1024
            && let Some(full) = writer.take()
        {
            bytes += full.bytes_written() as u64;
            full.close()?;
            file += 1;
            if file == CHUNKS_SIZE {
                file = 0;
                chunk += 1;
            }
        }
    }
    if let Some(w) = writer.take() {
        bytes += w.bytes_written() as u64;
        w.close()?;
    }

    // meta/episodes: one row per episode.
    let col = |f: fn(&(u64, u64, u64, u64, u64)) -> u64| -> Vec<i64> {
        ep_rows.iter().map(|r| f(r) as i64).collect()
    };
    let n_eps = metas.len();
    let mut cols = vec![
        Column::int64("episode_index", (0..n_eps as i64).collect())?,
        Column::list_string_one("tasks", vec![task_string.clone(); n_eps])?,
        Column::int64("length", col(|r| r.0))?,
        Column::int64("data/chunk_index", col(|r| r.1))?,
        Column::int64("data/file_index", col(|r| r.2))?,
        Column::int64("dataset_from_index", col(|r| r.3))?,
        Column::int64("dataset_to_index", col(|r| r.4))?,
    ];
    if !ep_stats.is_empty() {
        let features = ep_stats.first().map(|s| s.len()).unwrap_or(0);
        for f in 0..features {
            let name = ep_stats
                .first()
                .and_then(|s| s.get(f))
                .map(|(n, _)| *n)
                .unwrap_or_default();
            let per_ep: Vec<FeatureStats> = ep_stats
                .iter()
                .filter_map(|s| s.get(f).map(|(_, st)| st.clone()))
                .collect();
            cols.extend(episode_columns(name, &per_ep)?);
        }
    }
    cols.push(Column::int64("meta/episodes/chunk_index", vec![0; n_eps])?);
    cols.push(Column::int64("meta/episodes/file_index", vec![0; n_eps])?);
    cols.push(Column::string(RB2_EPISODE_COLUMN, ep_json)?);
    let path = out.join(chunk_file("meta/episodes", 0, 0));
    let mut t = TableWriter::create(&path, &cols, Vec::new())?;
    t.write(cols)?;
    t.close()?;

    // meta/tasks.parquet
    let cols = vec![
        Column::int64("task_index", vec![task_index])?,
        Column::string("__index_level_0__", vec![task_string])?,
    ];
    let path = out.join("meta/tasks.parquet");
    let mut t = TableWriter::create(
        &path,
        &cols,
        vec![("pandas".into(), pandas_tasks_metadata().to_string())],
    )?;
    t.write(cols)?;
    t.close()?;

    // meta/stats.json over every frame.
    let mut stats = serde_json::Map::new();
    for (name, s) in totals.stats() {
        stats.insert(name.into(), s.to_json());
    }
    write_json(&out.join("meta/stats.json"), &Value::Object(stats))?;

    // meta/info.json
    let mut features = serde_json::Map::new();
    features.insert(
        "observation.state".into(),
        json!({"dtype": "float32", "shape": [2 * DOF], "names": info.state_names}),
    );
    features.insert(
        "action".into(),
        json!({"dtype": "float32", "shape": [DOF], "names": info.action_names}),
    );
    features.insert(
        IMAGE_KEY.into(),
        json!({"dtype": "image", "shape": [h, w, 3], "names": ["height", "width", "channels"]}),
    );
    for (name, dtype) in SCALARS {
        features.insert(
            name.into(),
            json!({"dtype": dtype, "shape": [1], "names": null}),
        );
    }
    let lerobot_info = json!({
        "codebase_version": CODEBASE_VERSION,
        "robot_type": info.robot,
        "total_episodes": n_eps,
        "total_frames": frames,
        "total_tasks": 1,
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": DATA_FILE_MB,
        "video_files_size_in_mb": 200,
        "fps": info.fps,
        "splits": {"train": format!("0:{n_eps}")},
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": null,
        "features": features,
        "rb2": info,
    });
    write_json(&out.join("meta/info.json"), &lerobot_info)?;
    Ok(ExportSummary {
        episodes: n_eps as u64,
        frames,
        data_files,
        bytes,
    })
}

fn write_json(path: &Path, value: &Value) -> Result<(), LeRobotError> {
    let text = serde_json::to_vec_pretty(value).map_err(|e| LeRobotError::Schema(e.to_string()))?;
    if let Some(dir) = path.parent() {
        fs::create_dir_all(dir).map_err(LeRobotError::io(dir))?;
    }
    fs::write(path, text).map_err(LeRobotError::io(path))
}
