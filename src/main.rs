//! The command line edge: parse flags, run, turn errors into one line and an exit code.

use std::process::ExitCode;

use clap::Parser;

mod cli;

fn main() -> ExitCode {
    // A panic's message may quote what it was working on (a URL with
    // credentials, a typed password): it goes through the masker too.
    std::panic::set_hook(Box::new(|info| {
        cli::output::err(format_args!("{info}"));
        let trace = std::backtrace::Backtrace::capture();
        if trace.status() == std::backtrace::BacktraceStatus::Captured {
            cli::output::err(format_args!("{trace}"));
        }
    }));
    let args = cli::Cli::parse();
    let runtime = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            cli::output::err(format_args!(
                "dreamscope: cannot start the async runtime: {e}"
            ));
            return ExitCode::from(2);
        }
    };
    match runtime.block_on(cli::run(args)) {
        Ok(code) => code,
        Err(e) => {
            // `{:#}` puts the whole chain of causes on one line.
            // Masked: a message may quote a URL with credentials.
            cli::output::err(format_args!("dreamscope: {e:#}"));
            ExitCode::from(2)
        }
    }
}
