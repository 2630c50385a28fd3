//! `sppm bench accuracy | scaling | model | plot | time-to-error`: the tables on standard output,
//! the files in `--out`.

use super::{exit_code, say};
use crate::bench::report;
use crate::cli::Bench;

pub async fn run(b: &Bench) -> i32 {
    let mut print = |line: String| say(format_args!("{line}"));
    let r = match b {
        Bench::Accuracy(a) => report::accuracy_command(a, &mut print).await,
        Bench::Scaling(a) => report::scaling_command(a, &mut print).await,
        Bench::Model(a) => report::model_command(a, &mut print),
        Bench::TimeToError(a) => report::time_to_error_command(a, &mut print).await,
        Bench::Plot {
            csv,
            out,
            fit_from,
            title,
        } => report::plot_command(csv, out, *fit_from, title, &mut print),
    };
    exit_code(r)
}
