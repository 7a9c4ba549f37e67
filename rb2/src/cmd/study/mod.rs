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
    /// Trains the methods once per task on the neutral profile (cached under
    /// OUT/cache, resumable), runs each lab's campaign under its own profile (lab-a, lab-b,
    /// lab-c: every method on the lab's test set, journaled) and a many-episode campaign
    /// under the neutral profile (the true scores); signs the labs' results into a seeded
    /// federation and derives its board with the node's own code (local Tukey HSD per lab,
    /// Plackett-Luce over them); then measures the raw-score shift between labs, Kendall's
    /// τ-b between the true order and the board's (and each lab's raw order), and, with the
    /// power analysis of `rb2 plan`, how many labs the board needs before its top method is
    /// separated from the runner-up. Writes OUT/validity.md, validity.json (every number,
    /// for recomputation), validity.rb2 (the federation's export: `rb2 reproduce`, `rb2
    /// plan`, `rb2 plot` read it) and the SVG charts.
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
