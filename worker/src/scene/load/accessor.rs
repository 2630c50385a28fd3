//! The checks every accessor passes before the gltf crate reads it (its
//! readers assert or allocate on what a crafted file says).

/// `Err(why)` unless `acc` is an accessor of `dims` whose component type
/// is one of `types`: the gltf crate's readers reach `unreachable!()` on
/// any other (an index accessor of floats, found by the fuzz target
/// `gltf_loader`).
pub(super) fn check_kind(
    acc: &gltf::Accessor,
    what: &str,
    dims: gltf::accessor::Dimensions,
    types: &[gltf::accessor::DataType],
) -> Result<(), String> {
    if acc.dimensions() != dims || !types.contains(&acc.data_type()) {
        return Err(format!(
            "{what} accessor {}: {:?} {:?} (must be {dims:?} of {types:?})",
            acc.index(),
            acc.dimensions(),
            acc.data_type()
        ));
    }
    Ok(())
}

/// `Err(why)` if reading `acc` would trip the gltf crate or exhaust memory:
/// a bufferView stride shorter than the element (an assert in the crate),
/// or a count whose elements exceed what a scene may hold (a sparse
/// accessor of 4e9 elements and no bufferView is all zeros but for its
/// overrides, and allocated 48 GB), or sparse indices glTF forbids.
pub(super) fn check_accessor(
    acc: &gltf::Accessor,
    what: &str,
    buffers: &[Vec<u8>],
) -> Result<(), String> {
    let size = acc.size();
    if let Some(stride) = acc.view().and_then(|v| v.stride())
        && stride < size
    {
        return Err(format!(
            "{what} accessor {}: its bufferView's byteStride {stride} is shorter than its element ({size} bytes)",
            acc.index()
        ));
    }
    let bytes = acc.count() as u64 * size as u64;
    if bytes > sppm_proto::bundle::MAX_SCENE_BYTES {
        return Err(format!(
            "{what} accessor {}: {} elements of {size} bytes are more than a scene may hold ({} bytes)",
            acc.index(),
            acc.count(),
            sppm_proto::bundle::MAX_SCENE_BYTES
        ));
    }
    if acc.count() == 0 {
        return Err(format!(
            "{what} accessor {}: its count is 0 (glTF 2.0 asks at least 1)",
            acc.index()
        ));
    }
    check_sparse(acc, what, buffers)
}

/// glTF 2.0, 3.6.2.3: a sparse accessor's indices strictly increase and
/// stay below the accessor's count. The gltf crate's reader applies the
/// ones that do and silently drops the rest (an index past the count, or
/// one out of order), so a malformed file rendered; here it is refused,
/// naming the accessor and the first offending index.
fn check_sparse(acc: &gltf::Accessor, what: &str, buffers: &[Vec<u8>]) -> Result<(), String> {
    let Some(sparse) = acc.sparse() else {
        return Ok(());
    };
    let at = acc.index();
    let (n, count) = (sparse.count(), acc.count());
    if n == 0 || n > count {
        return Err(format!(
            "{what} accessor {at}: its sparse count {n} is not in 1..={count} (its count)"
        ));
    }
    let indices = sparse.indices();
    let view = indices.view();
    let size = indices.index_type().size();
    let stride = view.stride().unwrap_or(size);
    let past = || {
        format!("{what} accessor {at}: its sparse indices reach past the end of their bufferView")
    };
    let bytes = buffers
        .get(view.buffer().index())
        .and_then(|b| b.get(view.offset()..view.offset().checked_add(view.length())?))
        .ok_or_else(past)?;
    let mut previous: Option<u64> = None;
    for k in 0..n {
        let start = k
            .checked_mul(stride)
            .and_then(|o| o.checked_add(indices.offset()))
            .ok_or_else(past)?;
        let b = bytes.get(start..start + size).ok_or_else(past)?;
        let i = match b {
            [x] => u64::from(*x),
            [x, y] => u64::from(u16::from_le_bytes([*x, *y])),
            [x, y, z, w] => u64::from(u32::from_le_bytes([*x, *y, *z, *w])),
            _ => return Err(past()),
        };
        if i >= count as u64 {
            return Err(format!(
                "{what} accessor {at}: sparse index {i} (entry {k}) is not below its count {count}"
            ));
        }
        if let Some(p) = previous
            && i <= p
        {
            return Err(format!(
                "{what} accessor {at}: sparse index {i} (entry {k}) follows {p}; glTF asks them strictly increasing"
            ));
        }
        previous = Some(i);
    }
    Ok(())
}
