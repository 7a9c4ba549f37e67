//! `rb2 dataset export|import --format lerobot`: RB2 episode datasets as LeRobot v3.0
//! datasets and back (the work is `rb2_robot::lerobot`; the mapping is `robot/EPISODES.md`).
//!
//! The import writes an ordinary episode dataset directory, so `rb2 train --data` needs no
//! second reader: a lab's LeRobot demos train the baselines as `rb2 collect` demos do.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, Subcommand, ValueEnum};
use rb2_protocol::task::Task;
use rb2_robot::lerobot::{self, ImportOptions};

#[derive(Debug, Subcommand)]
pub enum DatasetCommand {
    /// Write an episode dataset (`rb2 collect --out DIR`) as a dataset of another format.
    Export(ExportArgs),
    /// Read a dataset of another format into a new episode dataset that `rb2 train --data`
    /// takes.
    Import(ImportArgs),
}

/// The dataset formats rb2 converts to and from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// LeRobot v3.0 (parquet with embedded PNG images; `LeRobotDataset(repo_id, root=DIR)`).
    Lerobot,
}

#[derive(Debug, Args)]
pub struct ExportArgs {
    #[arg(long, value_enum)]
    pub format: Format,
    /// The episode dataset directory to export.
    #[arg(long)]
    pub data: PathBuf,
    /// The dataset root to create (must not exist, or be empty).
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, Args)]
pub struct ImportArgs {
    #[arg(long, value_enum)]
    pub format: Format,
    /// The dataset root to read.
    #[arg(long)]
    pub from: PathBuf,
    /// The episode dataset directory to write.
    #[arg(long)]
    pub out: PathBuf,
    /// The episodes' RB2 task (required unless the dataset is an rb2 export).
    #[arg(long)]
    pub task: Option<Task>,
    /// The camera feature to read.
    #[arg(long, default_value = lerobot::IMAGE_KEY)]
    pub image_key: String,
}

pub fn run(cmd: DatasetCommand, json: bool) -> anyhow::Result<()> {
    match cmd {
        DatasetCommand::Export(a) => {
            let Format::Lerobot = a.format;
            let s = lerobot::export(&a.data, &a.out)
                .with_context(|| format!("exporting {} as a LeRobot dataset", a.data.display()))?;
            if json {
                crate::cmd::print_json(&s)?;
            } else {
                outln!(
                    "{} episodes ({} frames) to {} as LeRobot {} ({} data files, {} bytes)",
                    s.episodes,
                    s.frames,
                    a.out.display(),
                    lerobot::CODEBASE_VERSION,
                    s.data_files,
                    s.bytes
                );
            }
        }
        DatasetCommand::Import(a) => {
            let Format::Lerobot = a.format;
            let opts = ImportOptions {
                task: a.task,
                image_key: a.image_key,
            };
            let s = lerobot::import(&a.from, &a.out, &opts)
                .with_context(|| format!("importing the LeRobot dataset {}", a.from.display()))?;
            if json {
                crate::cmd::print_json(&s)?;
            } else {
                outln!(
                    "{} episodes ({} frames) to {}{}",
                    s.episodes,
                    s.frames,
                    a.out.display(),
                    if s.rb2_metadata {
                        " (an rb2 export: its episodes' metadata restored)"
                    } else {
                        ""
                    }
                );
            }
        }
    }
    Ok(())
}
