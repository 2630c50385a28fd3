//! Which integrators each `sppm render` flag is for, in one table, and the
//! flags the command line gave (rather than defaulted): a flag given to an
//! integrator that does not read it is refused by name. Before,
//! `--integrator pt --spp 100000 --photons-per-iteration 5` ran with the
//! photon count silently ignored (issue 45).

use super::{Cli, Command, Integrator};
use clap::parser::ValueSource;
use clap::{ArgMatches, CommandFactory, FromArgMatches};

use Integrator::{Pm, Ppm, Pt, Sppm};
const PROGRESSIVE: &[Integrator] = &[Sppm, Ppm];

/// The integrators the flag with clap id `id` is for; `None`: every one.
pub fn integrators_of(id: &str) -> Option<&'static [Integrator]> {
    Some(match id {
        "spp" | "tile_size" => &[Pt, Pm],
        "global_photons" | "caustic_photons" | "pm_k" | "pm_max_radius" | "final_gather"
        | "pm_direct" | "irradiance_cache" | "pm_term" => &[Pm],
        "ppm_samples" => &[Ppm],
        "photon_batch" => &[Sppm, Ppm, Pm],
        "fan_in"
        | "coordinator_fan_in"
        | "take_stripes"
        | "camera_pass"
        | "metrics"
        | "status"
        | "shutter"
        | "iterations"
        | "photons_per_iteration"
        | "kernel"
        | "photon_sampler"
        | "chain_photons"
        | "camera_sampler"
        | "specular_paths"
        | "edge_paths"
        | "max_photon_depth"
        | "target_error"
        | "confidence"
        | "target_coverage"
        | "error_floor"
        | "alpha"
        | "radius_photons"
        | "eye_rays"
        | "eye_points"
        | "initial_radius"
        | "radius_footprints"
        | "snapshot_every"
        | "checkpoint"
        | "checkpoint_every"
        | "resume"
        | "resume_if_present" => PROGRESSIVE,
        _ => return None,
    })
}

/// `Err(why)` naming the first flag of `given` (clap ids) that is not for
/// `integrator`.
pub fn check(integrator: Integrator, given: &[String]) -> Result<(), String> {
    for id in given {
        if let Some(for_them) = integrators_of(id)
            && !for_them.contains(&integrator)
        {
            let names: Vec<String> = for_them.iter().map(|i| name(*i)).collect();
            return Err(format!(
                "--{} is for --integrator {}, not {}: {} ignores it",
                id.replace('_', "-"),
                names.join(" and "),
                name(integrator),
                name(integrator)
            ));
        }
    }
    Ok(())
}

fn name(i: Integrator) -> String {
    format!("{i:?}").to_lowercase()
}

/// The ids of the arguments `m` has from the command line or the
/// environment (not from a default).
fn given(m: &ArgMatches) -> Vec<String> {
    m.ids()
        .filter(|id| {
            matches!(
                m.value_source(id.as_str()),
                Some(ValueSource::CommandLine | ValueSource::EnvVariable)
            )
        })
        .map(|id| id.to_string())
        .collect()
}

impl Cli {
    /// [`clap::Parser::parse`], with a render's given flags recorded in
    /// `RenderArgs::given`.
    pub fn parse_given() -> Cli {
        Cli::from_given(&Cli::command().get_matches()).unwrap_or_else(|e| e.exit())
    }

    /// [`clap::Parser::try_parse_from`], recording the given flags too.
    pub fn try_parse_given<I, T>(argv: I) -> Result<Cli, clap::Error>
    where
        I: IntoIterator<Item = T>,
        T: Into<std::ffi::OsString> + Clone,
    {
        Cli::from_given(&Cli::command().try_get_matches_from(argv)?)
    }

    fn from_given(m: &ArgMatches) -> Result<Cli, clap::Error> {
        let mut cli = Cli::from_arg_matches(m)?;
        if let (Command::Render(args), Some(("render", sub))) = (&mut cli.command, m.subcommand()) {
            args.given = given(sub);
        }
        Ok(cli)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn given_of(flags: &[&str]) -> Vec<String> {
        let argv = ["sppm", "render", "s.gltf", "--out", "x.exr"];
        match Cli::try_parse_given(argv.iter().chain(flags))
            .unwrap()
            .command
        {
            Command::Render(a) => a.given,
            _ => unreachable!(),
        }
    }

    #[test]
    fn a_flag_given_to_an_integrator_that_ignores_it_is_named() {
        let g = given_of(&["--integrator", "pt", "--spp", "4", "--alpha", "0.5"]);
        let e = check(Pt, &g).unwrap_err();
        assert!(
            e.starts_with("--alpha is for --integrator sppm and ppm, not pt"),
            "{e}"
        );
        assert!(check(Pt, &given_of(&["--spp", "4", "--seed", "2"])).is_ok());
        // A default is not a given flag.
        assert!(!given_of(&[]).contains(&"alpha".to_string()));
        let e = check(Sppm, &given_of(&["--pm-k", "50"])).unwrap_err();
        assert!(e.contains("--pm-k is for --integrator pm, not sppm"), "{e}");
        assert!(check(Ppm, &given_of(&["--ppm-samples", "4"])).is_ok());
        assert!(check(Sppm, &given_of(&["--ppm-samples", "4"])).is_err());
    }

    /// Every flag of `sppm render` is in the table or meant for every
    /// integrator: a new flag must be placed (this list then changes).
    #[test]
    fn every_render_flag_is_placed() {
        let cmd = Cli::command();
        let render = cmd.find_subcommand("render").unwrap();
        let mut everyone: Vec<&str> = render
            .get_arguments()
            .map(|a| a.get_id().as_str())
            .filter(|id| integrators_of(id).is_none())
            .collect();
        everyone.sort();
        assert_eq!(
            everyone,
            [
                "aovs",
                "aperture",
                "connect",
                "deadline",
                "focus_distance",
                "height",
                "integrator",
                "listen",
                "max_depth",
                "out",
                "progress_every",
                "quiet",
                "scene",
                "seed",
                "time_limit",
                "tls_ca",
                "tls_cert",
                "tls_domain",
                "tls_key",
                "token",
                "width",
                "workers",
            ]
        );
    }
}
