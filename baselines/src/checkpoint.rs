//! Checkpoints: a directory per save, written atomically, verified on load.
//!
//! ```text
//! OUT/LATEST                  name of the newest complete checkpoint directory
//! OUT/ckpt-000012/spec.json   ModelSpec: method, task, horizon, the full TrainConfig
//!                 norm.json   NormStats (images, actions, joints, MOReL's statistics)
//!                 meta.json   CheckpointMeta: hashes, epoch, seed, whether training finished
//!                 weights.safetensors   every tensor, prefixed net./dyn./rew.
//!                 manifest.json         BLAKE3 of each file above
//! ```
//!
//! A save goes to a temporary directory, every file and the directory are fsynced, then it
//! is renamed into place and `LATEST` is replaced by rename, so a crash leaves either the
//! old or the new checkpoint, never half of one. Loading checks the manifest hashes, the
//! safetensors structure (header, offsets, exact length), the method and task, and every
//! tensor's name and shape against the network the spec describes; each failure is a typed
//! error.

use std::collections::BTreeMap;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use rb2_protocol::task::Task;
use serde::{Deserialize, Serialize};
use tch::{Device, Tensor};

use crate::data::norm::NormStats;
use crate::error::{BaselineError, io};
use crate::method::Method;
use crate::model::{Model, ModelSpec};
use rb2_protocol::ids::Digest;
use rb2_protocol::results::MethodIdentity;

pub const CHECKPOINT_FORMAT_VERSION: u32 = 1;
const FILES: [&str; 4] = ["spec.json", "norm.json", "meta.json", "weights.safetensors"];
pub const WEIGHTS: &str = "weights.safetensors";

/// Facts about one save.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckpointMeta {
    pub format_version: u32,
    pub method: Method,
    pub task: Task,
    /// Implementation version, method and preset: see `identity`.
    pub code_hash: Digest,
    /// The training recipe: see `identity`.
    pub config_hash: Digest,
    /// BLAKE3 over the training episodes (and pose pairs) read.
    pub data_hash: String,
    pub seed: u64,
    /// Epochs done (over all stages) and planned.
    pub epoch: usize,
    pub total_epochs: usize,
    pub complete: bool,
    pub last_loss: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    format_version: u32,
    files: BTreeMap<String, String>,
}

/// A verified checkpoint on disk.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    pub dir: PathBuf,
    pub meta: CheckpointMeta,
    pub spec: ModelSpec,
    pub norm: NormStats,
    /// BLAKE3 of `weights.safetensors`.
    pub weights_hash: Digest,
}

fn corrupt(dir: &Path, reason: impl Into<String>) -> BaselineError {
    BaselineError::CheckpointCorrupt {
        path: dir.to_path_buf(),
        reason: reason.into(),
    }
}

fn write_synced(path: &Path, bytes: &[u8]) -> Result<(), BaselineError> {
    let mut f = fs::File::create(path).map_err(io(path))?;
    f.write_all(bytes).map_err(io(path))?;
    f.sync_all().map_err(io(path))
}

fn sync_dir(dir: &Path) -> Result<(), BaselineError> {
    fs::File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(io(dir))
}

fn json<T: Serialize>(v: &T) -> Result<Vec<u8>, BaselineError> {
    serde_json::to_vec_pretty(v).map_err(|e| BaselineError::Config(e.to_string()))
}

/// Writes a checkpoint of `model` into `out` and points `out/LATEST` at it; older
/// checkpoint directories are removed afterwards. Returns the new directory.
pub fn save(
    out: &Path,
    model: &Model,
    norm: &NormStats,
    meta: &CheckpointMeta,
) -> Result<PathBuf, BaselineError> {
    fs::create_dir_all(out).map_err(io(out))?;
    let name = format!("ckpt-{:06}", meta.epoch);
    let tmp = out.join(format!(".tmp-{name}-{}", std::process::id()));
    if tmp.exists() {
        fs::remove_dir_all(&tmp).map_err(io(&tmp))?;
    }
    fs::create_dir_all(&tmp).map_err(io(&tmp))?;
    write_synced(&tmp.join("spec.json"), &json(&model.spec)?)?;
    write_synced(&tmp.join("norm.json"), &json(norm)?)?;
    write_synced(&tmp.join("meta.json"), &json(meta)?)?;
    let weights = tmp.join(WEIGHTS);
    let named = model.named_tensors();
    let cpu: Vec<(String, Tensor)> = named
        .iter()
        .map(|(n, t)| (n.clone(), t.to_device(Device::Cpu)))
        .collect();
    Tensor::write_safetensors(&cpu, &weights)?;
    fs::File::open(&weights)
        .and_then(|f| f.sync_all())
        .map_err(io(&weights))?;
    let mut files = BTreeMap::new();
    for f in FILES {
        let p = tmp.join(f);
        let bytes = fs::read(&p).map_err(io(&p))?;
        files.insert(f.to_owned(), blake3::hash(&bytes).to_hex().to_string());
    }
    write_synced(
        &tmp.join("manifest.json"),
        &json(&Manifest {
            format_version: CHECKPOINT_FORMAT_VERSION,
            files,
        })?,
    )?;
    sync_dir(&tmp)?;
    let dest = out.join(&name);
    if dest.exists() {
        fs::remove_dir_all(&dest).map_err(io(&dest))?;
    }
    fs::rename(&tmp, &dest).map_err(io(&dest))?;
    sync_dir(out)?;
    let latest_tmp = out.join(".LATEST.tmp");
    write_synced(&latest_tmp, format!("{name}\n").as_bytes())?;
    fs::rename(&latest_tmp, out.join("LATEST")).map_err(io(out))?;
    sync_dir(out)?;
    // Prune superseded saves (best effort would hide a full disk: report failures).
    for e in fs::read_dir(out).map_err(io(out))?.filter_map(Result::ok) {
        let n = e.file_name().to_string_lossy().into_owned();
        if n.starts_with("ckpt-") && n != name {
            fs::remove_dir_all(e.path()).map_err(io(e.path()))?;
        }
    }
    Ok(dest)
}

/// The checkpoint directory `dir` names: itself if it holds `manifest.json`, else the one
/// its `LATEST` file points to. None if `dir` has neither (no training has saved there).
pub fn resolve(dir: &Path) -> Result<Option<PathBuf>, BaselineError> {
    if dir.join("manifest.json").is_file() {
        return Ok(Some(dir.to_path_buf()));
    }
    let latest = dir.join("LATEST");
    match fs::read_to_string(&latest) {
        Ok(name) => {
            let name = name.trim();
            if name.is_empty() || name.contains('/') || name.contains("..") {
                return Err(corrupt(dir, format!("LATEST names {name:?}")));
            }
            Ok(Some(dir.join(name)))
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(io(&latest)(e)),
    }
}

/// Checks the structure of a safetensors file: header length, JSON header, every tensor's
/// dtype, shape and offsets, and that the offsets cover the data exactly.
pub fn validate_safetensors(path: &Path) -> Result<(), BaselineError> {
    let bad = |reason: String| BaselineError::Safetensors {
        path: path.to_path_buf(),
        reason,
    };
    let bytes = fs::read(path).map_err(io(path))?;
    if bytes.len() < 8 {
        return Err(bad(format!(
            "{} bytes, shorter than the header length",
            bytes.len()
        )));
    }
    let mut n = [0u8; 8];
    n.copy_from_slice(&bytes[..8]);
    let n = u64::from_le_bytes(n) as usize;
    let data_start = 8usize
        .checked_add(n)
        .filter(|&e| e <= bytes.len())
        .ok_or_else(|| bad(format!("header of {n} bytes in a file of {}", bytes.len())))?;
    let header: BTreeMap<String, serde_json::Value> =
        serde_json::from_slice(&bytes[8..data_start]).map_err(|e| bad(format!("header: {e}")))?;
    let data_len = bytes.len() - data_start;
    let mut end = 0usize;
    for (name, v) in &header {
        if name == "__metadata__" {
            continue;
        }
        let size = match v.get("dtype").and_then(|d| d.as_str()) {
            Some("F64" | "I64" | "U64") => 8,
            Some("F32" | "I32" | "U32") => 4,
            Some("F16" | "BF16" | "I16" | "U16") => 2,
            Some("U8" | "I8" | "BOOL") => 1,
            other => return Err(bad(format!("{name}: dtype {other:?}"))),
        };
        let shape: Vec<usize> = v
            .get("shape")
            .and_then(|s| s.as_array())
            .map(|a| {
                a.iter()
                    .filter_map(|x| x.as_u64().map(|x| x as usize))
                    .collect()
            })
            .ok_or_else(|| bad(format!("{name}: no shape")))?;
        let offs: Vec<usize> = v
            .get("data_offsets")
            .and_then(|s| s.as_array())
            .map(|a| {
                a.iter()
                    .filter_map(|x| x.as_u64().map(|x| x as usize))
                    .collect()
            })
            .filter(|o: &Vec<usize>| o.len() == 2)
            .ok_or_else(|| bad(format!("{name}: no data_offsets")))?;
        let want = shape.iter().product::<usize>() * size;
        if offs[0] > offs[1] || offs[1] - offs[0] != want {
            return Err(bad(format!("{name}: offsets {offs:?} for {want} bytes")));
        }
        if offs[1] > data_len {
            return Err(bad(format!(
                "{name} ends at byte {} of a {data_len}-byte data section (truncated)",
                offs[1]
            )));
        }
        end = end.max(offs[1]);
    }
    if end != data_len {
        return Err(bad(format!("tensors cover {end} of {data_len} data bytes")));
    }
    Ok(())
}

fn parse<T: for<'de> Deserialize<'de>>(dir: &Path, name: &str) -> Result<T, BaselineError> {
    let p = dir.join(name);
    let bytes = fs::read(&p).map_err(io(&p))?;
    serde_json::from_slice(&bytes).map_err(|e| corrupt(dir, format!("{name}: {e}")))
}

impl Checkpoint {
    /// Opens and verifies the checkpoint `dir` names (see [`resolve`]).
    pub fn open(dir: &Path) -> Result<Checkpoint, BaselineError> {
        let dir = resolve(dir)?
            .ok_or_else(|| corrupt(dir, "no checkpoint here (neither manifest.json nor LATEST)"))?;
        let manifest: Manifest = parse(&dir, "manifest.json")?;
        if manifest.format_version != CHECKPOINT_FORMAT_VERSION {
            return Err(corrupt(
                &dir,
                format!("format version {}", manifest.format_version),
            ));
        }
        validate_safetensors(&dir.join(WEIGHTS))?;
        for f in FILES {
            let want = manifest
                .files
                .get(f)
                .ok_or_else(|| corrupt(&dir, format!("manifest lacks {f}")))?;
            let p = dir.join(f);
            let got = blake3::hash(&fs::read(&p).map_err(io(&p))?)
                .to_hex()
                .to_string();
            if &got != want {
                return Err(corrupt(
                    &dir,
                    format!("{f} has hash {got}, manifest says {want}"),
                ));
            }
        }
        if manifest.files.len() != FILES.len() {
            return Err(corrupt(&dir, "manifest lists unknown files"));
        }
        let meta: CheckpointMeta = parse(&dir, "meta.json")?;
        let spec: ModelSpec = parse(&dir, "spec.json")?;
        let norm: NormStats = parse(&dir, "norm.json")?;
        if meta.method != spec.method || meta.task != spec.task {
            return Err(corrupt(&dir, "meta.json and spec.json disagree"));
        }
        // Present and equal to the file's hash: checked in the loop above.
        let weights_hash: Digest = manifest
            .files
            .get(WEIGHTS)
            .and_then(|h| h.parse().ok())
            .ok_or_else(|| corrupt(&dir, "manifest's weights hash is not 64 hex digits"))?;
        Ok(Checkpoint {
            dir,
            meta,
            spec,
            norm,
            weights_hash,
        })
    }

    /// What this checkpoint is: the code and config it was trained with, its weights.
    pub fn identity(&self) -> MethodIdentity {
        MethodIdentity {
            code_hash: self.meta.code_hash,
            config_hash: self.meta.config_hash,
            weights_hash: self.weights_hash,
        }
    }

    /// Refuses a checkpoint of another task or method.
    pub fn expect(&self, task: Option<Task>, method: Option<Method>) -> Result<(), BaselineError> {
        if let Some(t) = task
            && t != self.spec.task
        {
            return Err(BaselineError::CheckpointTask {
                path: self.dir.clone(),
                found: self.spec.task,
                expected: t,
            });
        }
        if let Some(m) = method
            && m != self.spec.method
        {
            return Err(BaselineError::CheckpointMethod {
                path: self.dir.clone(),
                found: self.spec.method,
                expected: m.name().into(),
            });
        }
        Ok(())
    }

    /// Builds the network of the spec on `device` and loads the weights into it.
    pub fn load_model(&self, device: Device) -> Result<Model, BaselineError> {
        let model = Model::new(self.spec.clone(), device);
        load_weights(&model, &self.dir.join(WEIGHTS))?;
        Ok(model)
    }
}

/// Copies the tensors of a safetensors file into `model`, checking names and shapes.
pub fn load_weights(model: &Model, path: &Path) -> Result<(), BaselineError> {
    let file: BTreeMap<String, Tensor> = Tensor::read_safetensors(path)?.into_iter().collect();
    let targets = model.named_tensors();
    for (name, t) in &targets {
        let src = file
            .get(name)
            .ok_or_else(|| corrupt(path, format!("tensor {name} missing")))?;
        if src.size() != t.size() {
            return Err(BaselineError::CheckpointShape {
                path: path.to_path_buf(),
                name: name.clone(),
                found: src.size(),
                expected: t.size(),
            });
        }
    }
    if file.len() != targets.len() {
        let extra: Vec<&String> = file
            .keys()
            .filter(|k| !targets.iter().any(|(n, _)| n == *k))
            .collect();
        return Err(corrupt(path, format!("unexpected tensors {extra:?}")));
    }
    tch::no_grad(|| {
        for (name, t) in &targets {
            if let Some(src) = file.get(name) {
                let mut dst = t.shallow_clone();
                dst.copy_(&src.to_device(t.device()).to_kind(t.kind()));
            }
        }
    });
    Ok(())
}
