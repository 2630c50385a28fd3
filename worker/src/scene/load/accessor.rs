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
/// overrides, and allocated 48 GB).
pub(super) fn check_accessor(acc: &gltf::Accessor, what: &str) -> Result<(), String> {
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
    Ok(())
}
