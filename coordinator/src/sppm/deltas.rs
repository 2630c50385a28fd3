//! A batch's deltas from the wire, checked: nothing unchecked reaches the
//! statistics.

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

fn u32s(b: &[u8]) -> impl Iterator<Item = u32> + '_ {
    b.chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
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
    ) -> Result<Deltas, String> {
        if (msg.iteration, msg.first, msg.count) != (iteration, first, count) {
            return Err(format!(
                "answered batch ({}, {}, {}) for ({iteration}, {first}, {count})",
                msg.iteration, msg.first, msg.count
            ));
        }
        let n = msg.regions.len() / 4;
        if msg.regions.len() != n * 4
            || msg.phi.len() != n * 12
            || msg.m.len() != n * 4
            || msg.bias.len() != n * 12
        {
            return Err(format!(
                "inconsistent delta sizes: {} region bytes, {} flux bytes, {} count bytes, {} bias bytes",
                msg.regions.len(),
                msg.phi.len(),
                msg.m.len(),
                msg.bias.len()
            ));
        }
        let ids: Vec<u32> = u32s(&msg.regions).collect();
        let mut prev: Option<u32> = None;
        for &j in &ids {
            if j as usize >= regions {
                return Err(format!(
                    "region {j} is outside the image's {regions} regions"
                ));
            }
            if prev.is_some_and(|p| p >= j) {
                return Err(format!("regions are not strictly increasing at {j}"));
            }
            prev = Some(j);
        }
        let m: Vec<u32> = u32s(&msg.m).collect();
        if let Some(k) = m.iter().position(|&v| v == 0) {
            return Err(format!("region {} has photon count 0", ids[k]));
        }
        let flat: Vec<f32> = u32s(&msg.phi).map(f32::from_bits).collect();
        if let Some(v) = flat.iter().find(|v| !v.is_finite() || **v < 0.0) {
            return Err(format!("flux {v} is not finite and non-negative"));
        }
        let phi = flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        let flat: Vec<f32> = u32s(&msg.bias).map(f32::from_bits).collect();
        if let Some(v) = flat.iter().find(|v| !v.is_finite()) {
            return Err(format!("bias {v} is not finite"));
        }
        let bias = flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        Ok(Deltas {
            first,
            regions: ids,
            phi,
            m,
            bias,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg(regions: &[u32], phi: &[f32], m: &[u32]) -> pb::PhotonDeltas {
        let b = |v: Vec<u8>| bytes::Bytes::from(v);
        pb::PhotonDeltas {
            iteration: 3,
            first: 100,
            count: 50,
            regions: b(regions.iter().flat_map(|v| v.to_le_bytes()).collect()),
            phi: b(phi.iter().flat_map(|v| v.to_le_bytes()).collect()),
            m: b(m.iter().flat_map(|v| v.to_le_bytes()).collect()),
            seconds: 0.0,
            bias: b(vec![0u8; m.len() * 12]),
        }
    }

    #[test]
    fn good_deltas_pass_and_every_fault_is_named() {
        let ok = msg(&[1, 5], &[1.0, 2.0, 3.0, 0.0, 0.0, 0.5], &[2, 1]);
        let d = Deltas::check(&ok, 3, 100, 50, 10).unwrap();
        assert_eq!(d.regions, vec![1, 5]);
        assert_eq!(d.phi[1], [0.0, 0.0, 0.5]);
        let e = |m: pb::PhotonDeltas| Deltas::check(&m, 3, 100, 50, 10).unwrap_err();
        assert!(e(msg(&[1, 10], &[0.0; 6], &[1, 1])).contains("outside"));
        assert!(e(msg(&[5, 1], &[0.0; 6], &[1, 1])).contains("strictly increasing"));
        assert!(e(msg(&[1], &[f32::NAN, 0.0, 0.0], &[1])).contains("not finite"));
        assert!(e(msg(&[1], &[-1.0, 0.0, 0.0], &[1])).contains("non-negative"));
        assert!(e(msg(&[1], &[0.0; 3], &[0])).contains("count 0"));
        assert!(e(msg(&[1], &[0.0; 2], &[1])).contains("inconsistent"));
        assert!(
            Deltas::check(&ok, 4, 100, 50, 10)
                .unwrap_err()
                .contains("answered batch")
        );
    }
}
