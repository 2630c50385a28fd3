//! One file per subcommand of `sppm`, each `run(args) -> exit code`: what
//! it prints and how it fails. The binary only parses and dispatches.

pub mod average;
pub mod bench;
pub mod compare;
pub mod render;

use std::io::Write;

/// A line on standard output that does not panic when stdout is closed
/// (`sppm ... | head`).
pub(crate) fn say(line: std::fmt::Arguments) {
    let _ = writeln!(std::io::stdout(), "{line}");
}

/// The exit code of a command's result: 0, or 1 after printing the error.
pub(crate) fn exit_code<E: std::fmt::Display>(r: Result<(), E>) -> i32 {
    match r {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}
