//! The coordinator's checks of what workers answer, on any message: the
//! first byte picks the message, the rest is its protobuf encoding. A
//! photon partial (of an 8 x 8 image, 1,000 photons, regions [16, 48) of
//! a stripe) or a tile (8 x 8 at the origin): checked, or refused as a
//! data-loss fault; never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use prost::Message;
use sppm_coordinator::sppm::CheckedPartial;
use sppm_coordinator::tiles::{Rect, check_result};
use sppm_proto::pb;

fuzz_target!(|data: &[u8]| {
    let Some((&kind, msg)) = data.split_first() else {
        return;
    };
    if kind % 2 == 0 {
        if let Ok(r) = pb::PhotonPartial::decode(msg) {
            let _ = CheckedPartial::check(&r, r.iteration, 1000, 64);
            let _ = CheckedPartial::check_in(&r, r.iteration, 1000, 64, (16, 48));
        }
    } else if let Ok(r) = pb::TileResult::decode(msg) {
        let asked = Rect {
            x0: 0,
            y0: 0,
            x1: 8,
            y1: 8,
        };
        // Radiance, and the denoiser's guides (7 floats a pixel, signed).
        let _ = check_result(&r, &asked, pb::TileIntegrator::Pt as i32);
        let _ = check_result(&r, &asked, pb::TileIntegrator::Aov as i32);
    }
});
