//! `rb2 train`: train one baseline (or the vision stack's pose pre-training) on the data
//! `rb2 collect` recorded, into a resumable checkpoint directory (feature `torch`).
//!
//! The work is `rb2_baselines::train`; this module parses the flags and draws the progress
//! bar (stage, epoch, loss, samples/s, ETA). Run it again after an interrupt (Ctrl-C,
//! kill -9) and it resumes from the last checkpoint.

use std::path::PathBuf;

use clap::Args;
use rb2_baselines::{DeviceChoice, Method, Preset};
use rb2_protocol::task::Task;

fn parse_method(s: &str) -> Result<Method, String> {
    s.parse()
        .map_err(|e: rb2_baselines::BaselineError| e.to_string())
}

fn parse_preset(s: &str) -> Result<Preset, String> {
    s.parse()
        .map_err(|e: rb2_baselines::BaselineError| e.to_string())
}

fn parse_device(s: &str) -> Result<DeviceChoice, String> {
    s.parse()
        .map_err(|e: rb2_baselines::BaselineError| e.to_string())
}

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// pose, bc-open, ndp, bc-closed, bc-lstm or morel.
    #[arg(long, value_parser = parse_method)]
    pub method: Method,
    /// Task: pouring, scooping, zipping or insertion.
    #[arg(long)]
    pub task: Task,
    /// Data directory: dataset directories from `rb2 collect` (and `poses.rb2pose`).
    #[arg(long)]
    pub data: PathBuf,
    /// Checkpoint directory (created; an unfinished run there is resumed).
    #[arg(long)]
    pub out: PathBuf,
    /// rb2 (the paper's architecture and budgets, for a GPU), cpu (a lab without a GPU) or
    /// tiny (tests).
    #[arg(long, default_value = "cpu", value_parser = parse_preset)]
    pub preset: Preset,
    /// auto (CUDA when present), cpu or cuda (an error without CUDA).
    #[arg(long, default_value = "auto", value_parser = parse_device)]
    pub device: DeviceChoice,
    /// Seed of initialisation, shuffling and augmentation.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Set from the global `--json`.
    #[arg(skip)]
    pub json: bool,
}

pub fn run(mut args: TrainArgs, json: bool) -> anyhow::Result<()> {
    args.json |= json;
    let bar = super::collect::progress_bar(0, "train");
    let summary = rb2_baselines::train(
        args.method,
        args.task,
        &args.data,
        &args.out,
        args.preset,
        args.device,
        args.seed,
        &mut |p| {
            bar.set_length(p.total_epochs as u64);
            bar.set_position(p.epoch as u64);
            bar.set_message(format!(
                "{} loss {:.4} · {:.0} samples/s",
                p.stage, p.loss, p.samples_per_s
            ));
        },
    )?;
    bar.finish_and_clear();
    if args.json {
        crate::cmd::print_json(&serde_json::json!({
            "checkpoint": summary.checkpoint,
            "identity": summary.identity,
            "epochs_run": summary.epochs_run,
            "resumed_after": summary.resumed_after,
            "losses": summary.losses,
            "samples_per_s": summary.samples_per_s,
            "seconds": summary.seconds,
        }))?;
        return Ok(());
    }
    if let Some(e) = summary.resumed_after {
        outln!("resumed after epoch {e}");
    }
    for (stage, first, last) in &summary.losses {
        outln!("{stage}: loss {first:.4} -> {last:.4}");
    }
    outln!(
        "trained {} for {} ({} preset) in {:.1} s ({:.0} samples/s); checkpoint {}",
        args.method,
        args.task,
        args.preset.name(),
        summary.seconds,
        summary.samples_per_s,
        summary.checkpoint.display()
    );
    outln!(
        "code {}  config {}  weights {}",
        summary.identity.code_hash,
        summary.identity.config_hash,
        summary.identity.weights_hash
    );
    Ok(())
}
