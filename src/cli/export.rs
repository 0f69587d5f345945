//! `dreamscope export`: a session as an HTML report, world-model training
//! pairs, or an intrinsic-evaluation set.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use clap::{Args, ValueEnum};

use dreamscope::session::{html, intrinsic, training};

use super::output::errln;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// One self-contained HTML file (screenshots embedded).
    Html,
    /// World-model training pairs as JSONL (the fields of osunlp/Dreamer-V1-Data).
    Training,
    /// Intrinsic-evaluation states as JSONL, from the steps a person decided.
    Intrinsic,
}

#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The session folder.
    session: PathBuf,
    #[arg(long, value_enum)]
    format: Format,
    /// Write here instead of stdout. An existing file is kept unless --force.
    #[arg(short, long, value_name = "FILE")]
    output: Option<PathBuf>,
    /// Replace an existing output file.
    #[arg(long, requires = "output")]
    force: bool,
    /// With --format training: put each screenshot in as base64 PNG instead
    /// of its path (as `explore --embed-images`).
    #[arg(long)]
    embed_images: bool,
}

fn jsonl<T: serde::Serialize>(items: &[T]) -> anyhow::Result<String> {
    let mut out = String::new();
    for item in items {
        out.push_str(&serde_json::to_string(item)?);
        out.push('\n');
    }
    Ok(out)
}

pub fn run(args: ExportArgs) -> anyhow::Result<ExitCode> {
    // Refuse before doing the work.
    if let Some(out) = &args.output
        && out.exists()
        && !args.force
    {
        anyhow::bail!(
            "{} already exists: give another -o, or --force to replace it",
            out.display()
        );
    }
    let session = super::replay::open(&args.session)?;
    let (text, count) = match args.format {
        Format::Html => (html::render(&session)?, session.step_count()),
        Format::Training => {
            // Paths resolve from the folder the instances are written to.
            let base = match &args.output {
                Some(out) => out
                    .parent()
                    .filter(|p| !p.as_os_str().is_empty())
                    .unwrap_or(Path::new("."))
                    .to_path_buf(),
                None => PathBuf::from("."),
            };
            let form = if args.embed_images {
                training::ImageForm::Base64
            } else {
                training::ImageForm::Path { base: &base }
            };
            let items = training::training_instances(&session, form)?;
            (jsonl(&items)?, items.len())
        }
        Format::Intrinsic => {
            let items = intrinsic::intrinsic_states(&session)?;
            if items.is_empty() {
                errln!(
                    "dreamscope: no step of this session was decided by a person, so there are no states to export"
                );
            }
            (jsonl(&items)?, items.len())
        }
    };
    // The journal was masked as it was written; this catches credentials in
    // sessions written before that, and anything the renderers add.
    let text = super::output::masker().scrub(&text);
    match &args.output {
        Some(out) => {
            write_whole(out, &text)?;
            errln!("dreamscope: wrote {} ({count} items)", out.display());
        }
        None => std::io::stdout().write_all(text.as_bytes())?,
    }
    Ok(ExitCode::SUCCESS)
}

/// Writes beside the target and renames, so a failure never leaves half a
/// file in its place.
fn write_whole(path: &Path, text: &str) -> anyhow::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let mut tmp = tempfile::NamedTempFile::new_in(dir)
        .with_context(|| format!("cannot write in {}", dir.display()))?;
    tmp.write_all(text.as_bytes())?;
    tmp.persist(path)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}
