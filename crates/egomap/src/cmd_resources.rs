//! `egomap resources`: the flags, and the table of the threads and peak memory each command
//! needs for a given frame size, vocabulary and map size ([`egomap_pipeline::resources`]).

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use egomap_pipeline::resources::{estimate, ResourceParams, MB};

/// Flags of `egomap resources`.
#[derive(Debug, Args)]
pub struct ResourcesCmd {
    /// The vocabulary the videos will be quantised with (gives k and the descriptor).
    #[arg(long)]
    pub vocab: Option<PathBuf>,
    /// Words in the vocabulary, when no --vocab is given [default: 10000].
    #[arg(long, conflicts_with = "vocab")]
    pub k: Option<usize>,
    /// A video (or image folder) of the footage: its frame size.
    #[arg(long)]
    pub video: Option<PathBuf>,
    /// The footage's frame size, WIDTHxHEIGHT, when no --video is given [default: 1920x1080].
    #[arg(long, conflicts_with = "video", value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// The long-side cap the stages decode at (as their --max-side) [default: 640].
    #[arg(long, default_value_t = 640)]
    pub max_side: u32,
    /// Views the map will hold at most (stations × views per station) [default: 600, 50
    /// stations of 12 views].
    #[arg(long, default_value_t = 600)]
    pub views: usize,
    /// Hours of video the map will see: for its revision at each video's end it keeps every
    /// visit's words, about 80 MB an hour of feature-rich video [default: 10; 0 for a map
    /// made with --revise off].
    #[arg(long, default_value_t = 10.0, value_parser = crate::options::non_negative)]
    pub revise_hours: f64,
    /// Images of a vocabulary training collection [default: 100000].
    #[arg(long, default_value_t = 100_000)]
    pub images: usize,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

fn parse_size(s: &str) -> std::result::Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("{s}: expected WIDTHxHEIGHT, e.g. 1920x1080"))?;
    let n = |v: &str| {
        v.trim()
            .parse::<u32>()
            .ok()
            .filter(|v| *v > 0)
            .ok_or_else(|| format!("{s}: {v} is not a size in pixels"))
    };
    Ok((n(w)?, n(h)?))
}

impl ResourcesCmd {
    /// The estimate these flags ask for.
    pub fn params(&self) -> ResourceParams {
        ResourceParams {
            vocab: self.vocab.clone(),
            k: self.k.unwrap_or(10_000),
            video: self.video.clone(),
            size: self.size.unwrap_or((1920, 1080)),
            max_side: self.max_side,
            views: self.views,
            revise_hours: self.revise_hours,
            images: self.images,
        }
    }
}

/// Run `egomap resources`.
pub fn run(cmd: &ResourcesCmd) -> Result<()> {
    let (what, needs) = estimate(&cmd.params())?;
    if cmd.json {
        let doc = serde_json::json!({ "for": what, "commands": needs });
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(());
    }
    println!("{what}:");
    println!(
        "{:<12} {:>7} {:>10}  made of",
        "command", "threads", "memory"
    );
    for n in &needs {
        println!(
            "{:<12} {:>7} {:>7.0} MB  {}",
            n.command,
            n.threads,
            n.memory_bytes as f64 / MB,
            n.note
        );
    }
    println!("(memory: peak upper bounds; threads: RAYON_NUM_THREADS or the cores)");
    Ok(())
}
