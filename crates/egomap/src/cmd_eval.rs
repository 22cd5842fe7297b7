//! `egomap eval`: AMI and companions of visit assignments against ground truth.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

/// Flags of `egomap eval`.
#[derive(Debug, Args)]
pub struct EvalCmd {
    /// Visit assignments CSV written by `egomap map` or `egomap run`.
    #[arg(long)]
    pub assignments: PathBuf,
    /// Ground-truth annotation CSV (`start_frame,end_frame,kind,station`).
    #[arg(long)]
    pub gt: PathBuf,
    /// Columns of the contingency table to print at most.
    #[arg(long, default_value_t = 30)]
    pub max_columns: usize,
}

/// Run `egomap eval`.
pub fn run(cmd: &EvalCmd) -> Result<()> {
    let predicted = egomap_eval::read_assignments(&cmd.assignments)?;
    let truth = egomap_eval::read_annotation(&cmd.gt)?;
    let report = egomap_eval::evaluate(&predicted, &truth)
        .with_context(|| format!("evaluating {}", cmd.assignments.display()))?;
    println!("{report}");
    println!("{}", report.contingency_table(cmd.max_columns));
    Ok(())
}
