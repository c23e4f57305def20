//! The `uio-fdi` command: parses arguments, calls the library, maps errors to
//! exit codes (0 success, 1 a computation that failed on valid input, 2 bad
//! input: files, fields, flags, or an output that cannot be written).

mod cli;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let mut text = format!("error: {e}");
            let mut source = std::error::Error::source(&e);
            while let Some(s) = source {
                // thiserror's transparent/`{source}` messages already include
                // the cause; print only causes that add something.
                let msg = s.to_string();
                if !e.to_string().contains(&msg) {
                    text.push_str(&format!("\n  caused by: {msg}"));
                }
                source = s.source();
            }
            cli::say(&cli::in_flags(&text));
            ExitCode::from(e.exit_code())
        }
    }
}
