//! Reading the regions of a checkpoint of 256 pixels (16 x 16), as the
//! tests that look inside one need.

/// The byte offset of the first region's (N, R^2, tau) in a checkpoint of
/// 256 pixels: bincode's standard encoding writes a vector's length 256 as
/// the varint 0xFB 0x00 0x01, then each region as five little-endian f64
/// (40 bytes), and right after them the direct light's vector, of the same
/// length: the one place where two such lengths lie 3 + 256 x 40 bytes apart.
pub fn first_region(bytes: &[u8]) -> usize {
    let len = [0xFB, 0x00, 0x01];
    let gap = 3 + 256 * 40;
    (0..bytes.len() - gap - 3)
        .find(|&i| bytes[i..i + 3] == len && bytes[i + gap..i + gap + 3] == len)
        .expect("the regions in the checkpoint")
        + 3
}

/// The 256 regions' (N, R^2).
pub fn regions(bytes: &[u8]) -> Vec<(f64, f64)> {
    let at = first_region(bytes);
    let f = |o: usize| f64::from_le_bytes(bytes[o..o + 8].try_into().unwrap());
    (0..256)
        .map(|k| (f(at + 40 * k), f(at + 40 * k + 8)))
        .collect()
}
