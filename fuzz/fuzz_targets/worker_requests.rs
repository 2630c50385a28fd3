//! Every request conversion of the worker on any message: the first byte
//! picks the message, the rest is its protobuf encoding. Each converts to
//! a checked job or is refused with a named error; never a panic, and
//! never an allocation past what the request's own bounds allow.
#![no_main]

use libfuzzer_sys::fuzz_target;
use prost::Message;
use sppm_proto::{codec, pb};
use sppm_worker::service::{IterationJob, PmTileJob, TileJob, photon_batch};

fuzz_target!(|data: &[u8]| {
    let Some((&kind, msg)) = data.split_first() else {
        return;
    };
    match kind % 5 {
        0 => {
            if let Ok(r) = pb::IterationRequest::decode(msg) {
                let _ = IterationJob::try_from(&r);
            }
        }
        1 => {
            if let Ok(r) = pb::TileRequest::decode(msg) {
                let _ = TileJob::try_from(&r);
                let _ = PmTileJob::try_from(&r);
            }
        }
        2 => {
            if let Ok(r) = pb::PhotonBatch::decode(msg) {
                let _ = photon_batch(&r);
            }
        }
        3 => {
            if let Ok(r) = pb::PhotonMaps::decode(msg) {
                for (b, what) in [
                    (&r.global_direct, "global direct"),
                    (&r.global_caustic, "global caustic"),
                    (&r.global_indirect, "global indirect"),
                    (&r.caustic, "caustic"),
                ] {
                    let _ = codec::unpack_photons(b, what);
                }
            }
        }
        _ => {
            if let Ok(r) = pb::RecordLevel::decode(msg) {
                let _ = codec::unpack_records(&r.records, "records");
            }
        }
    }
});
