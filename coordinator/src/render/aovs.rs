//! `sppm render --aovs albedo,normal,depth`: the guides a denoiser takes
//! (OpenImageDenoise's albedo and normal, a compositor's depth), traced as
//! one tiled pass on the workers before the render, so that they are on
//! disk from the first snapshot and survive a render that is stopped. The
//! workers trace them (`TILE_INTEGRATOR_AOV`); here they are only cut into
//! files.

use super::RenderError;
use crate::cli::{AovArg, RenderArgs};
use crate::cluster::Cluster;
use crate::output::{Image, Plane, Written};
use crate::{settings, tiles};
use sppm_proto::pb;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Camera samples a pixel of the guides: an edge's albedo and normal are
/// its pixel's mean to a few percent (the same box filter as the image),
/// for a small cost beside any render (first hits only).
pub const AOV_SPP: u32 = 16;

/// The file of guide `aov` beside `out`: `STEM.albedo.exr` and so on.
pub fn file_name(out: &Path, aov: AovArg) -> PathBuf {
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = match aov {
        AovArg::Albedo => "albedo",
        AovArg::Normal => "normal",
        AovArg::Depth => "depth",
    };
    out.with_file_name(format!("{stem}.{name}.exr"))
}

/// The guides `--aovs` names, each once, in its order.
pub fn asked(args: &RenderArgs) -> Vec<AovArg> {
    let mut asked: Vec<AovArg> = Vec::new();
    for a in &args.aovs {
        if !asked.contains(a) {
            asked.push(*a);
        }
    }
    asked
}

/// The request of the guides' tiles: the path tracer's camera (size,
/// seed, lens, depth) with [`AOV_SPP`] samples.
fn request(args: &RenderArgs, hash: &[u8; 32], width: u32, height: u32) -> pb::TileRequest {
    pb::TileRequest {
        integrator: pb::TileIntegrator::Aov as i32,
        spp: AOV_SPP,
        ..settings::pt_request(args, hash, width, height)
    }
}

/// Splits the guides' 7 floats a pixel into the files `args` asks for.
fn files(
    args: &RenderArgs,
    (width, height): (u32, u32),
    guides: &[f32],
) -> Vec<(PathBuf, Written)> {
    let channels = |from: usize, n: usize| -> Vec<f32> {
        guides
            .chunks_exact(tiles::AOV_CHANNELS)
            .flat_map(|g| g[from..from + n].iter().copied())
            .collect()
    };
    asked(args)
        .into_iter()
        .map(|aov| {
            let rgb = |from| {
                Written::Exr(Arc::new(Image {
                    width,
                    height,
                    rgb: channels(from, 3),
                }))
            };
            let what = match aov {
                AovArg::Albedo => rgb(0),
                AovArg::Normal => rgb(3),
                AovArg::Depth => Written::ExrPlane(Arc::new(Plane {
                    width,
                    height,
                    v: channels(6, 1),
                })),
            };
            (file_name(&args.out, aov), what)
        })
        .collect()
}

/// Traces the guides `args` asks for on `cluster` and writes them.
pub async fn write(
    args: &RenderArgs,
    cluster: &mut Cluster,
    size: (u32, u32),
) -> Result<(), RenderError> {
    if args.aovs.is_empty() {
        return Ok(());
    }
    let template = request(args, &cluster.scene_hash(), size.0, size.1);
    let guides = tiles::render_channels(
        cluster,
        template,
        args.tiled.tile_size,
        tiles::Takers::Live,
        Arc::new(|_| {}),
    )
    .await?;
    crate::output::write_all(files(args, size, &guides))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[test]
    fn each_guide_gets_its_channels_and_its_file() {
        let cli = crate::cli::Cli::parse_from([
            "sppm",
            "render",
            "s.gltf",
            "--out",
            "o/r.exr",
            "--aovs",
            "depth,albedo,normal,depth",
        ]);
        let crate::cli::Command::Render(args) = cli.command else {
            unreachable!()
        };
        // Two pixels: albedo, normal, depth each.
        let g = [
            0.1, 0.2, 0.3, 0.0, 1.0, 0.0, 2.5, //
            0.4, 0.5, 0.6, -1.0, 0.0, 0.0, 1e10,
        ];
        let out = files(&args, (2, 1), &g);
        let names: Vec<_> = out.iter().map(|(p, _)| p.display().to_string()).collect();
        assert_eq!(names, ["o/r.depth.exr", "o/r.albedo.exr", "o/r.normal.exr"]);
        match (&out[0].1, &out[1].1, &out[2].1) {
            (Written::ExrPlane(d), Written::Exr(a), Written::Exr(n)) => {
                assert_eq!(d.v, [2.5, 1e10]);
                assert_eq!(a.rgb, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]);
                assert_eq!(n.rgb, [0.0, 1.0, 0.0, -1.0, 0.0, 0.0]);
            }
            _ => panic!("the guides' kinds"),
        }
    }
}
