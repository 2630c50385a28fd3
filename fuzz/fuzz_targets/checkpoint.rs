//! The checkpoint decoder on any body: the input is sealed with its own
//! BLAKE3 checksum (as someone who edits a checkpoint on purpose would),
//! and decoded for the identity its own head names, so that the fuzzer
//! reaches past the checksum and the identity into the statistics. A
//! checkpoint, or an error naming the file; never a panic or a huge
//! allocation. Seed: `tests/data/cornell-16x16-it2.ckpt` without its sum.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sppm_coordinator::sppm::checkpoint;

fuzz_target!(|body: &[u8]| {
    let mut sealed = body.to_vec();
    sealed.extend_from_slice(blake3::hash(body).as_bytes());
    let Some(identity) = checkpoint::peek_identity(body) else {
        return;
    };
    for alpha in [0.7, 2.0 / 3.0] {
        let _ = checkpoint::decode(&sealed, "fuzz.ckpt", &identity, alpha);
    }
});
