//! Vertex attributes as floats, whatever their component type: floats as
//! stored, integers normalized as glTF 2.0 (3.11) says, or taken as they
//! are where `KHR_mesh_quantization` allows unnormalized ones (positions
//! and texture coordinates, which the node's matrix then scales).

use gltf::accessor::{DataType, Item, Iter};

/// The component types an attribute may have, by semantic: the core
/// specification's, and with `KHR_mesh_quantization` the extension's.
pub(super) fn allowed(semantic: &str, quantized: bool) -> &'static [DataType] {
    use DataType::*;
    match (semantic, quantized) {
        ("TEXCOORD", false) => &[F32, U8, U16],
        (_, false) => &[F32],
        ("POSITION" | "TEXCOORD", true) => &[F32, I8, U8, I16, U16],
        (_, true) => &[F32, I8, I16],
    }
}

/// `Err(why)` unless `acc`'s integers are normalized where the semantic
/// needs them to be: NORMAL and TANGENT always, TEXCOORD in core glTF.
pub(super) fn check_normalized(
    acc: &gltf::Accessor,
    semantic: &str,
    quantized: bool,
) -> Result<(), String> {
    let needs = match semantic {
        "POSITION" => false,
        "TEXCOORD" => !quantized,
        _ => true,
    };
    if needs && acc.data_type() != DataType::F32 && !acc.normalized() {
        return Err(format!(
            "{semantic} accessor {}: integer components must be normalized",
            acc.index()
        ));
    }
    Ok(())
}

/// The elements of `acc` (checked by the caller for kind, stride and
/// count) as floats; `None` when they reach past their buffer.
pub(super) fn read<const N: usize>(
    acc: &gltf::Accessor,
    buffers: &[Vec<u8>],
) -> Option<Vec<[f32; N]>>
where
    [f32; N]: Item,
    [i8; N]: Item,
    [u8; N]: Item,
    [i16; N]: Item,
    [u16; N]: Item,
{
    if acc.count() == 0 {
        return Some(Vec::new());
    }
    let get = |b: gltf::Buffer| buffers.get(b.index()).map(Vec::as_slice);
    let norm = acc.normalized();
    // glTF 3.11: normalized, signed c / (2^(b-1) - 1) clamped to -1 and
    // unsigned c / (2^b - 1) (where the clamp does nothing); otherwise c.
    let q = |c: f32, max: f32| if norm { (c / max).max(-1.0) } else { c };
    Some(match acc.data_type() {
        DataType::F32 => Iter::<[f32; N]>::new(acc.clone(), get)?.collect(),
        DataType::I8 => Iter::<[i8; N]>::new(acc.clone(), get)?
            .map(|a| a.map(|c| q(c as f32, 127.0)))
            .collect(),
        DataType::U8 => Iter::<[u8; N]>::new(acc.clone(), get)?
            .map(|a| a.map(|c| q(c as f32, 255.0)))
            .collect(),
        DataType::I16 => Iter::<[i16; N]>::new(acc.clone(), get)?
            .map(|a| a.map(|c| q(c as f32, 32767.0)))
            .collect(),
        DataType::U16 => Iter::<[u16; N]>::new(acc.clone(), get)?
            .map(|a| a.map(|c| q(c as f32, 65535.0)))
            .collect(),
        DataType::U32 => return None,
    })
}

/// The attribute `acc` (`label`, e.g. TEXCOORD_0, of `semantic`, e.g.
/// TEXCOORD) checked for its kind, normalization, stride and count, and
/// read as floats.
pub(super) fn attribute<const N: usize>(
    acc: &gltf::Accessor,
    label: &str,
    semantic: &str,
    dims: gltf::accessor::Dimensions,
    quantized: bool,
    buffers: &[Vec<u8>],
) -> Result<Vec<[f32; N]>, String>
where
    [f32; N]: Item,
    [i8; N]: Item,
    [u8; N]: Item,
    [i16; N]: Item,
    [u16; N]: Item,
{
    super::accessor::check_kind(acc, label, dims, allowed(semantic, quantized))?;
    check_normalized(acc, semantic, quantized)?;
    super::accessor::check_accessor(acc, label, buffers)?;
    read(acc, buffers).ok_or_else(|| {
        format!(
            "{label} accessor {} reaches past the end of its buffer",
            acc.index()
        )
    })
}
