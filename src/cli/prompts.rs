//! Prompt templates from a directory (`--prompts DIR`), and `dreamscope
//! prompts` to list the templates or write the built-ins out for editing.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;

use dreamscope::planner::prompts::{NAMES, Prompts, builtin, placeholders};

use super::output::{errln, outln};

#[derive(Debug, Args)]
pub struct PromptsArgs {
    /// Write every built-in template to DIR/NAME.txt (existing files are kept).
    #[arg(long, value_name = "DIR")]
    dump: Option<PathBuf>,
}

/// The built-in templates with those DIR holds (`NAME.txt`) put in their
/// place. A file whose name is not a template is an error, so a typo never
/// silently leaves the built-in in use.
pub fn load_dir(dir: &Path) -> anyhow::Result<Prompts> {
    let entries = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read the prompt directory {}", dir.display()))?;
    let mut overrides = BTreeMap::new();
    for entry in entries {
        let path = entry?.path();
        if path.extension().is_none_or(|x| x != "txt") {
            continue;
        }
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        overrides.insert(name, text);
    }
    Prompts::with_overrides(overrides).with_context(|| format!("in {}", dir.display()))
}

pub fn prompts_command(args: PromptsArgs) -> anyhow::Result<ExitCode> {
    let Some(dir) = args.dump else {
        outln!("prompt templates (override any with --prompts DIR holding NAME.txt):");
        for name in NAMES {
            let gets = placeholders(name)
                .iter()
                .map(|p| format!("{{{{{p}}}}}"))
                .collect::<Vec<_>>()
                .join(" ");
            outln!("  {name:<22} {gets}");
        }
        return Ok(ExitCode::SUCCESS);
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    for name in NAMES {
        let path = dir.join(format!("{name}.txt"));
        if path.exists() {
            errln!("dreamscope: kept {} (it exists)", path.display());
            continue;
        }
        std::fs::write(&path, builtin(name))
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    errln!(
        "dreamscope: the templates are in {}; edit them and pass --prompts {}",
        dir.display(),
        dir.display()
    );
    Ok(ExitCode::SUCCESS)
}
