//! `dreamscope sandbox`: serve the built-in websites until Ctrl-C.

use std::process::ExitCode;

use clap::{Args, ValueEnum};

use dreamscope::sandbox::{Site, start_sites};

use super::output::{errln, outln};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SiteChoice {
    Shop,
    Classifieds,
    Forum,
    All,
}

impl SiteChoice {
    pub fn sites(self) -> Vec<Site> {
        match self {
            SiteChoice::Shop => vec![Site::Shop],
            SiteChoice::Classifieds => vec![Site::Classifieds],
            SiteChoice::Forum => vec![Site::Forum],
            SiteChoice::All => Site::ALL.to_vec(),
        }
    }
}

#[derive(Debug, Args)]
pub struct SandboxArgs {
    /// Which site to serve.
    #[arg(long, value_enum, default_value_t = SiteChoice::All)]
    site: SiteChoice,
    /// The first port; each further site takes the next one. 0 picks free ports.
    #[arg(long, default_value_t = 0)]
    port: u16,
}

pub async fn run(args: SandboxArgs) -> anyhow::Result<ExitCode> {
    let servers = start_sites(&args.site.sites(), args.port).await?;
    for server in &servers {
        outln!("{:<12} {}", server.site().name(), server.url());
    }
    errln!("serving on 127.0.0.1 only; POST /__reset restores the seed data; Ctrl-C stops");
    tokio::signal::ctrl_c().await?;
    for server in servers {
        server.shutdown().await;
    }
    Ok(ExitCode::SUCCESS)
}
