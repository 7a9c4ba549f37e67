//! The operator of a campaign on a real robot, at a terminal: each trial's placement is
//! shown (object, position, the simulator's picture) and confirmed with Enter; after the
//! episode the metric is typed in, checked against the protocol's definition; `p` pauses,
//! `s` skips a trial for later, `r` redoes it and `a` aborts the run, each asking for the
//! reason the operator log keeps. End of input aborts (nothing is guessed).

use std::io::{BufRead, Write};

use rb2_robot::campaign::CampaignError;
use rb2_robot::lab_campaign::attended::{After, Before, Operator, Trial, check_metric};

/// A person at a terminal: prompts on `out`, answers from `input`.
pub struct TerminalOperator<R: BufRead, W: Write> {
    pub input: R,
    pub out: W,
}

fn io(e: std::io::Error) -> CampaignError {
    CampaignError::Settings(format!("the operator's terminal: {e}"))
}

impl<R: BufRead, W: Write> TerminalOperator<R, W> {
    fn line(&mut self) -> Result<Option<String>, CampaignError> {
        self.out.flush().map_err(io)?;
        let mut line = String::new();
        match self.input.read_line(&mut line).map_err(io)? {
            0 => Ok(None),
            _ => Ok(Some(line.trim().to_string())),
        }
    }

    fn say(&mut self, text: &str) -> Result<(), CampaignError> {
        writeln!(self.out, "{text}").map_err(io)
    }

    /// The reason for `what`, asked until it is not empty; `None` at end of input.
    fn reason(&mut self, what: &str) -> Result<Option<String>, CampaignError> {
        loop {
            write!(self.out, "  reason to {what}: ").map_err(io)?;
            match self.line()? {
                None => return Ok(None),
                Some(r) if !r.is_empty() => return Ok(Some(r)),
                Some(_) => {}
            }
        }
    }
}

const ENDED: &str = "the operator's input ended";

impl<R: BufRead, W: Write> Operator for TerminalOperator<R, W> {
    fn before(&mut self, t: &Trial) -> Result<Before, CampaignError> {
        let p = &t.instance.position;
        self.say(&format!(
            "\ntrial {} of {} (slot {}), method {}",
            t.done + 1,
            t.total,
            t.slot,
            t.method
        ))?;
        self.say(&format!(
            "  place {} at test position {}: x {:.3} m, y {:.3} m, yaw {:.1}°",
            t.instance.object.name,
            p.id,
            f64::from(p.x_um) / 1e6,
            f64::from(p.y_um) / 1e6,
            f64::from(p.yaw_urad) / 1e6 * 180.0 / std::f64::consts::PI
        ))?;
        if let Some(picture) = t.picture {
            self.say(&format!("  the intended placement: {}", picture.display()))?;
        }
        loop {
            write!(
                self.out,
                "  [Enter] placed, go · p pause · s skip · a abort > "
            )
            .map_err(io)?;
            let Some(answer) = self.line()? else {
                return Ok(Before::Abort(ENDED.into()));
            };
            let (what, make): (&str, fn(String) -> Before) = match answer.as_str() {
                "" => return Ok(Before::Go),
                "p" => ("pause", Before::Pause),
                "s" => ("skip this trial", Before::Skip),
                "a" => ("abort the run", Before::Abort),
                other => {
                    self.say(&format!("  {other:?}? Enter, p, s or a"))?;
                    continue;
                }
            };
            return Ok(match self.reason(what)? {
                Some(r) => make(r),
                None => Before::Abort(ENDED.into()),
            });
        }
    }

    fn resume(&mut self) -> Result<(), CampaignError> {
        write!(self.out, "  paused · [Enter] resume > ").map_err(io)?;
        self.line().map(|_| ())
    }

    fn after(&mut self, t: &Trial) -> Result<After, CampaignError> {
        if let Some(why) = &t.failure {
            self.say(&format!("  the episode stopped early: {why}"))?;
        }
        self.say(&format!(
            "  {}: {} (a success at ≥ {})",
            t.metric.name,
            t.metric.definition(),
            t.metric.success_threshold()
        ))?;
        loop {
            write!(self.out, "  the metric · r redo · s skip · a abort > ").map_err(io)?;
            let Some(answer) = self.line()? else {
                return Ok(After::Abort(ENDED.into()));
            };
            let (what, make): (&str, fn(String) -> After) = match answer.as_str() {
                "r" => ("redo this trial", After::Redo),
                "s" => ("skip this trial", After::Skip),
                "a" => ("abort the run", After::Abort),
                number => {
                    match number
                        .parse::<f64>()
                        .map_err(|e| e.to_string())
                        .and_then(|m| check_metric(t.metric, m))
                    {
                        Ok(m) => return Ok(After::Metric(m)),
                        Err(why) => self.say(&format!("  {number:?}: {why}"))?,
                    }
                    continue;
                }
            };
            return Ok(match self.reason(what)? {
                Some(r) => make(r),
                None => After::Abort(ENDED.into()),
            });
        }
    }
}
