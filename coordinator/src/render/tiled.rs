//! `sppm render --integrator pt|pm`: one pass of `--spp` samples a pixel,
//! or with `--time-limit` passes of growing sample counts until the time
//! (or `--spp`, if given, as a bound) is spent ([`crate::passes`]), so an
//! equal-time comparison is one command for every integrator. Before, pt
//! ran all its `--spp` samples and ignored the time limit (issue 45).

use super::{RenderError, Rendered};
use crate::cli::{Integrator, RenderArgs};
use crate::cluster::Cluster;
use crate::output::Image;
use crate::passes::{Passes, pass_seed};
use crate::{settings, tiles};
use sppm_proto::pb;
use std::sync::Arc;

/// One pass of `spp` samples a pixel with seed `seed`: its image, and pm's
/// notes.
async fn pass(
    args: &RenderArgs,
    cluster: &mut Cluster,
    info: &pb::SceneInfo,
    (width, height): (u32, u32),
    (spp, seed): (Option<u32>, u64),
    tick: Arc<dyn Fn(u64) + Send + Sync>,
) -> Result<(Image, Vec<String>), RenderError> {
    let hash = cluster.scene_hash();
    if args.integrator == Integrator::Pm {
        let mut run = settings::pm_run(args, &hash, width, height, info);
        run.template.seed = seed;
        if let Some(k) = spp {
            run.template.spp = k;
        }
        let (img, report, mut notes) = crate::pm::render(cluster, &run, tick).await?;
        notes.push(report.describe());
        Ok((img, notes))
    } else {
        let mut template = settings::pt_request(args, &hash, width, height);
        template.seed = seed;
        if let Some(k) = spp {
            template.spp = k;
        }
        let img = tiles::render(
            cluster,
            template,
            args.tiled.tile_size,
            tiles::Takers::Newcomers,
            tick,
        )
        .await?;
        Ok((img, Vec::new()))
    }
}

/// The samples a pixel of one pass without a time limit: `--spp` or the
/// integrator's default.
fn spp_of(args: &RenderArgs, info: &pb::SceneInfo, hash: &[u8; 32], w: u32, h: u32) -> u32 {
    match args.integrator {
        Integrator::Pm => settings::pm_run(args, hash, w, h, info).template.spp,
        _ => settings::pt_request(args, hash, w, h).spp,
    }
}

/// Renders pt or pm as the module says; `progress` counts samples.
pub(super) async fn render(
    args: &RenderArgs,
    cluster: &mut Cluster,
    info: &pb::SceneInfo,
    (width, height): (u32, u32),
    progress: &indicatif::ProgressBar,
) -> Result<Rendered, RenderError> {
    let pixels = width as u64 * height as u64;
    let bar = progress.clone();
    let tick: Arc<dyn Fn(u64) + Send + Sync> = Arc::new(move |n| bar.inc(n));
    let Some(budget) = args.progressive.time_limit else {
        let spp = spp_of(args, info, &cluster.scene_hash(), width, height);
        progress.set_length(pixels * spp as u64);
        let (img, notes) = pass(
            args,
            cluster,
            info,
            (width, height),
            (None, args.camera.seed),
            tick,
        )
        .await?;
        return Ok(Rendered {
            img,
            samples: pixels * spp as u64,
            iterations: 1,
            interrupted: false,
            notes,
            beside: Vec::new(),
        });
    };
    let max_spp = args.tiled.spp.map_or(u64::MAX, u64::from);
    let mut passes = Passes::new(budget, max_spp, width, height);
    let mut notes = Vec::new();
    while let Some(k) = passes.next() {
        progress.set_length(pixels * (passes.spp + k as u64));
        let seed = pass_seed(args.camera.seed, passes.passes);
        let (img, n) = pass(
            args,
            cluster,
            info,
            (width, height),
            (Some(k), seed),
            tick.clone(),
        )
        .await?;
        passes.add(&img, k);
        notes = n;
    }
    notes.push(format!(
        "{} passes ({} samples a pixel) in the {budget} s time limit",
        passes.passes, passes.spp
    ));
    Ok(Rendered {
        img: passes.mean(),
        samples: pixels * passes.spp,
        iterations: passes.passes,
        interrupted: false,
        notes,
        beside: Vec::new(),
    })
}
