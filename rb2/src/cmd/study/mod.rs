//! `rb2 study …`: studies of RB2 itself, run end to end in the simulator and written as
//! reports into the repository. `validity` asks RB2's central question — do rankings transfer
//! between labs where raw scores do not?

use clap::Subcommand;

pub mod report;
pub mod validity;

#[derive(Debug, Subcommand)]
pub enum StudyCommand {
    /// Ranking validity: does the board, pooled from labs whose raw scores differ, recover
    /// the true order of the methods?
    ///
    /// Trains the methods per task in four rooms — the neutral profile and each lab's
    /// (lab-a, lab-b, lab-c) — and runs the neutral room's checkpoints for many episodes under
    /// the neutral profile: the true order. Each lab then runs a campaign (every method on the
    /// federation's test set, journaled) under its profile in two designs: `own`, RB2's
    /// protocol, with the checkpoints it trained itself, and `shared`, with the neutral
    /// room's, so that the room is all that differs. Per design, the labs' results are signed
    /// into a seeded federation whose board the node's own code derives (local Tukey HSD per
    /// lab, Plackett-Luce over them); the study measures the raw-score shift between labs,
    /// Kendall's τ-b between the true order and the board's (and each lab's raw order), and,
    /// with the power analysis of `rb2 plan`, how many labs the board needs before it
    /// separates the true top method from the runner-up. Data, checkpoints and journals are
    /// cached under OUT/cache (resumable). Writes OUT/validity.md, validity.json (every
    /// number, for recomputation), validity-own.rb2 and validity-shared.rb2 (the
    /// federations' exports: `rb2 reproduce`, `rb2 plan`, `rb2 plot` read them) and the SVG
    /// charts.
    ///
    /// Deterministic for a seed: the data, training (one libtorch thread), episodes, keys,
    /// record times and power simulation are all seeded, so the same seed and size give the
    /// same files; only the report's "Run" line (date, time taken, machine) changes.
    Validity(validity::ValidityArgs),
}

pub fn run(cmd: StudyCommand, json: bool) -> anyhow::Result<()> {
    match cmd {
        StudyCommand::Validity(args) => validity::run(args, json),
    }
}
