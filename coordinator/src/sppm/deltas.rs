//! A batch's deltas from the wire, checked: nothing unchecked reaches the
//! statistics. The arrays' layout and checks are `sppm_proto::codec`'s;
//! here, that the answer is of the batch that was asked for.

use crate::cluster::Fault;
use sppm_proto::codec::DeltaArrays;
use sppm_proto::pb;

/// Per-region sums of one photon batch.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Deltas {
    /// The batch's first photon: its place in the merge order.
    pub first: u64,
    pub regions: Vec<u32>,
    pub phi: Vec<[f32; 3]>,
    pub m: Vec<u32>,
    /// Bias-weighted flux (any sign).
    pub bias: Vec<[f32; 3]>,
}

impl Deltas {
    /// Checks a worker's answer to batch `(iteration, first, count)` of an
    /// image with `regions` pixels; `Err` says what was wrong.
    pub fn check(
        msg: &pb::PhotonDeltas,
        iteration: u64,
        first: u64,
        count: u32,
        regions: usize,
    ) -> Result<Deltas, Fault> {
        if (msg.iteration, msg.first, msg.count) != (iteration, first, count) {
            return Err(Fault::data_loss(format!(
                "answered batch ({}, {}, {}) for ({iteration}, {first}, {count})",
                msg.iteration, msg.first, msg.count
            )));
        }
        let a = DeltaArrays::decode(msg, regions)?;
        Ok(Deltas {
            first,
            regions: a.regions,
            phi: a.phi,
            m: a.m,
            bias: a.bias,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_answer_of_another_batch_is_refused_and_faults_are_named() {
        let a = DeltaArrays {
            regions: vec![1, 5],
            phi: vec![[1.0, 2.0, 3.0], [0.0, 0.0, 0.5]],
            m: vec![2, 1],
            bias: vec![[0.0; 3]; 2],
        };
        let msg = a.encode(3, 100, 50);
        let d = Deltas::check(&msg, 3, 100, 50, 10).unwrap();
        assert_eq!(
            (d.first, d.regions, d.phi[1]),
            (100, vec![1, 5], [0.0, 0.0, 0.5])
        );
        let e = Deltas::check(&msg, 4, 100, 50, 10).unwrap_err();
        assert!(e.message.contains("answered batch"), "{}", e.message);
        let e = Deltas::check(&msg, 3, 100, 50, 5).unwrap_err();
        assert!(e.message.contains("outside"), "{}", e.message);
    }
}
