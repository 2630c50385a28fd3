//! `sppm`: the coordinator's command line. Parsing and dispatch only; each
//! subcommand is a file of `sppm_coordinator::commands`.

use sppm_coordinator::cli::{Cli, Command};
use sppm_coordinator::commands;

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse_given();
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .expect("tokio runtime");
    let code = runtime.block_on(async {
        match &cli.command {
            Command::Render(args) => commands::render::run(args).await,
            Command::Compare {
                image,
                reference,
                exclude,
                worst,
            } => commands::compare::run(image, reference, exclude.exclude_above, *worst),
            Command::Average { images, out } => commands::average::run(images, out),
            Command::Bench(b) => commands::bench::run(b).await,
        }
    });
    // Local workers are killed as the runtime drops; exit after that.
    drop(runtime);
    std::process::exit(code);
}
