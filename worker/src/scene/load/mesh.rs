//! Section 3 of docs/scene-conventions.md: triangle primitives in world space.

use super::accessor::{check_accessor, check_kind};
use super::{Builder, SceneError, quantized};
use glam::{Mat4, Vec2, Vec3};
use gltf::mesh::Mode;

impl Builder<'_> {
    pub(super) fn primitive(
        &mut self,
        mesh: &gltf::Mesh,
        prim: &gltf::Primitive,
        world: Mat4,
        node: usize,
    ) -> Result<(), SceneError> {
        let file = self.file.clone();
        let err = |message: String| SceneError::Primitive {
            file: file.clone(),
            mesh: mesh.index(),
            name: mesh.name().unwrap_or("unnamed").to_string(),
            primitive: prim.index(),
            message,
        };
        let mode = prim.mode();
        if matches!(
            mode,
            Mode::Points | Mode::Lines | Mode::LineLoop | Mode::LineStrip
        ) {
            self.warn(format!(
                "mesh {} primitive {}: {:?} primitives are skipped",
                mesh.index(),
                prim.index(),
                mode
            ));
            return Ok(());
        }
        let pos_acc = prim
            .get(&gltf::Semantic::Positions)
            .ok_or_else(|| err("has no POSITION attribute".into()))?;
        let q = self.quantized;
        let positions: Vec<Vec3> = quantized::attribute::<3>(
            &pos_acc,
            "POSITION",
            "POSITION",
            gltf::accessor::Dimensions::Vec3,
            q,
            &self.buffers,
        )
        .map_err(err)?
        .into_iter()
        .map(Vec3::from)
        .collect();
        if let Some(acc) = prim.indices() {
            use gltf::accessor::{DataType::*, Dimensions::Scalar};
            check_kind(&acc, "index", Scalar, &[U8, U16, U32]).map_err(err)?;
            check_accessor(&acc, "index", &self.buffers).map_err(err)?;
        }
        let material = self.material(prim.material())?;
        if let Some(i) = positions.iter().position(|p| !p.is_finite()) {
            return Err(err(format!("POSITION of vertex {i} is not finite")));
        }
        let n = positions.len();
        let indices = read_indices(prim, &self.buffers, n).map_err(err)?;
        let mut triangles = assemble(&indices, mode);
        // glTF 2.0, 3.7.4: under a world matrix of negative determinant (a
        // mirror) the front faces are the clockwise ones, so the front
        // stays the side the author meant (n_g is taken from the winding).
        if world.determinant() < 0.0 {
            for t in &mut triangles {
                t.swap(1, 2);
            }
        }
        if triangles.is_empty() {
            return Ok(());
        }
        let animated = self.animated.is_some();
        let normals = vertex_normals(prim, &self.buffers, q, n, world, animated).map_err(err)?;
        let normals_ignored = animated && prim.get(&gltf::Semantic::Normals).is_some();

        let sets = self.materials[material as usize].uv_sets();
        let mut uvs: [Option<Vec<Vec2>>; 2] = [None, None];
        for set in 0..2 {
            if sets[set] {
                uvs[set] = self.uv_set(mesh, prim, set, n).map_err(err)?;
            }
        }
        if normals_ignored {
            self.warn(
                "NORMAL attributes are ignored in an animated scene: shading uses the flat geometric normal"
                    .into(),
            );
        }
        if prim.get(&gltf::Semantic::Colors(0)).is_some() {
            self.warn("vertex colours are ignored".into());
        }

        let world_pos: Vec<Vec3> = positions
            .iter()
            .map(|&p| world.transform_point3(p))
            .collect();
        if let Some(i) = world_pos.iter().position(|p| !p.is_finite()) {
            return Err(err(format!("vertex {i} is not finite in world space")));
        }
        let tangents = self
            .tangents(
                mesh,
                prim,
                material,
                &uvs,
                &triangles,
                (&world_pos, normals.as_deref(), world),
            )
            .map_err(err)?;
        let first_tri = self.tris.len();
        self.add_triangles(
            triangles,
            material,
            Vertices {
                local: &positions,
                world: &world_pos,
                normals: normals.as_deref(),
                uvs: &uvs,
                sets,
                tangents: tangents.as_deref(),
            },
        );
        if let Some(anim) = self.animated.as_mut() {
            anim.instances.push((node, first_tri..self.tris.len()));
        }
        Ok(())
    }

    /// The tangents of a normal-mapped primitive's triangles (the file's
    /// TANGENT, or MikkTSpace's from the normal texture's coordinate set);
    /// `None`, with a warning, where the map cannot be used.
    #[allow(clippy::type_complexity)]
    fn tangents(
        &mut self,
        mesh: &gltf::Mesh,
        prim: &gltf::Primitive,
        material: u32,
        uvs: &[Option<Vec<Vec2>>; 2],
        triangles: &[[u32; 3]],
        (world_pos, normals, world): (&[Vec3], Option<&[Vec3]>, Mat4),
    ) -> Result<Option<Vec<[glam::Vec4; 3]>>, String> {
        let animated = self.animated.is_some();
        let q = self.quantized;
        let normal_set = self.materials[material as usize]
            .normal_tex
            .map(|t| t.set as usize);
        let normal_mapped = normal_set.is_some();
        Ok(match normal_set.and_then(|s| uvs[s].as_ref()) {
            Some(uv) if !animated => {
                let t = super::tangents::tangents(
                    prim,
                    &self.buffers,
                    q,
                    triangles,
                    world_pos,
                    normals,
                    uv,
                    world,
                );
                Some(t?)
            }
            _ if normal_mapped => {
                self.warn(format!(
                    "mesh {} primitive {}: its normal map is ignored ({})",
                    mesh.index(),
                    prim.index(),
                    if animated {
                        "an animated scene poses no tangents"
                    } else {
                        "no texture coordinates of its set"
                    }
                ));
                None
            }
            _ => None,
        })
    }

    /// Adds a primitive's triangles in world space with their material and
    /// per-triangle attributes; zero-area ones are dropped and counted.
    fn add_triangles(&mut self, triangles: Vec<[u32; 3]>, material: u32, v: Vertices<'_>) {
        for (k, [a, b, c]) in triangles.into_iter().enumerate() {
            let t = [
                v.world[a as usize],
                v.world[b as usize],
                v.world[c as usize],
            ];
            let cross = (t[1] - t[0]).cross(t[2] - t[0]);
            // Zero-area triangles can never be hit and would divide by zero
            // as lights: dropped, and counted in a warning.
            if !(cross.length_squared() > 0.0) || !cross.is_finite() {
                self.degenerate += 1;
                continue;
            }
            self.tris.push(t);
            self.tri_material.push(material);
            if let Some(anim) = self.animated.as_mut() {
                anim.local_tris.push([
                    v.local[a as usize],
                    v.local[b as usize],
                    v.local[c as usize],
                ]);
            }
            for set in (0..2).filter(|&s| v.sets[s]) {
                let uv = |i: u32| v.uvs[set].as_ref().map_or(Vec2::ZERO, |u| u[i as usize]);
                // Indexed by triangle: the ones before without this set get zeros.
                self.tri_uv[set].resize(self.tris.len() - 1, [Vec2::ZERO; 3]);
                self.tri_uv[set].push([uv(a), uv(b), uv(c)]);
            }
            if let Some(t) = v.tangents {
                // Indexed by triangle, like the normals below.
                self.tri_tangents
                    .resize(self.tris.len() - 1, [glam::Vec4::ZERO; 3]);
                self.tri_tangents.push(t[k]);
            }
            if let Some(ns) = v.normals {
                // The triangles before the first with normals get zeros:
                // "none" (`Scene::shading_normal_at`).
                self.tri_ns.resize(self.tris.len() - 1, [Vec3::ZERO; 3]);
                self.tri_ns
                    .push([ns[a as usize], ns[b as usize], ns[c as usize]]);
            }
        }
    }

    /// TEXCOORD_`set` of a primitive whose material reads it; `None`, with
    /// a warning, when the primitive has none (its textures are then read
    /// at (0, 0)).
    fn uv_set(
        &mut self,
        mesh: &gltf::Mesh,
        prim: &gltf::Primitive,
        set: usize,
        n: usize,
    ) -> Result<Option<Vec<Vec2>>, String> {
        let label = format!("TEXCOORD_{set}");
        let Some(acc) = prim.get(&gltf::Semantic::TexCoords(set as u32)) else {
            self.warn(format!(
                "mesh {} primitive {}: textured material but no {label}; textures read at (0, 0)",
                mesh.index(),
                prim.index()
            ));
            return Ok(None);
        };
        let dims = gltf::accessor::Dimensions::Vec2;
        let uv = quantized::attribute::<2>(
            &acc,
            &label,
            "TEXCOORD",
            dims,
            self.quantized,
            &self.buffers,
        )?;
        if uv.len() != n {
            return Err(format!("{label} has {} entries for {n} vertices", uv.len()));
        }
        Ok(Some(uv.into_iter().map(Vec2::from).collect()))
    }
}

/// A primitive's NORMAL attribute in world space (the inverse transpose of
/// `world`, normalized); `None` when it has none, or in an `animated`
/// scene, which poses its triangles but not their normals (the caller
/// warns). A normal that is zero or not finite becomes zero, which shades
/// with the geometric normal.
fn vertex_normals(
    prim: &gltf::Primitive,
    buffers: &[Vec<u8>],
    quantized: bool,
    n: usize,
    world: Mat4,
    animated: bool,
) -> Result<Option<Vec<Vec3>>, String> {
    let Some(acc) = prim.get(&gltf::Semantic::Normals) else {
        return Ok(None);
    };
    let dims = gltf::accessor::Dimensions::Vec3;
    let normals = quantized::attribute::<3>(&acc, "NORMAL", "NORMAL", dims, quantized, buffers)?;
    if animated {
        return Ok(None);
    }
    let normals: Vec<Vec3> = normals.into_iter().map(Vec3::from).collect();
    if normals.len() != n {
        return Err(format!(
            "NORMAL has {} entries for {n} vertices",
            normals.len()
        ));
    }
    let m = glam::Mat3::from_mat4(world).inverse().transpose();
    Ok(Some(
        normals
            .into_iter()
            .map(|v| {
                let w = (m * v).normalize_or_zero();
                if w.is_finite() { w } else { Vec3::ZERO }
            })
            .collect(),
    ))
}

/// Vertex triples of a triangle list, strip or fan (glTF 2.0, 3.7.2.1).
fn assemble(idx: &[u32], mode: Mode) -> Vec<[u32; 3]> {
    match mode {
        Mode::Triangles => idx.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        Mode::TriangleStrip => (0..idx.len().saturating_sub(2))
            .map(|i| {
                let (a, b) = (i + 1 + i % 2, i + 2 - i % 2);
                [idx[i], idx[a], idx[b]]
            })
            .collect(),
        Mode::TriangleFan => (1..idx.len().saturating_sub(1))
            .map(|i| [idx[i], idx[i + 1], idx[0]])
            .collect(),
        _ => Vec::new(),
    }
}

/// A primitive's vertices as its triangles take them: positions (local,
/// for an animation's poses, and in world space), normals, texture
/// coordinate sets (`sets[k]`: set k is read), tangents by triangle.
struct Vertices<'a> {
    local: &'a [Vec3],
    world: &'a [Vec3],
    normals: Option<&'a [Vec3]>,
    uvs: &'a [Option<Vec<Vec2>>; 2],
    sets: [bool; 2],
    tangents: Option<&'a [[glam::Vec4; 3]]>,
}

/// A primitive's indices (all its `n` vertices in order without an index
/// accessor), each checked to name one of them.
fn read_indices(prim: &gltf::Primitive, buffers: &[Vec<u8>], n: usize) -> Result<Vec<u32>, String> {
    let reader = prim.reader(|b| buffers.get(b.index()).map(Vec::as_slice));
    let indices: Vec<u32> = match prim.indices() {
        None => (0..n as u32).collect(),
        Some(acc) if acc.count() == 0 => Vec::new(),
        Some(acc) => reader
            .read_indices()
            .ok_or_else(|| {
                format!(
                    "index accessor {} reaches past the end of its buffer",
                    acc.index()
                )
            })?
            .into_u32()
            .collect(),
    };
    if let Some((k, &i)) = indices.iter().enumerate().find(|(_, i)| **i as usize >= n) {
        return Err(format!("index {k} is {i}, but there are only {n} vertices"));
    }
    Ok(indices)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strips_and_fans_keep_the_winding() {
        assert_eq!(
            assemble(&[0, 1, 2, 3], Mode::TriangleStrip),
            vec![[0, 1, 2], [1, 3, 2]]
        );
        assert_eq!(
            assemble(&[0, 1, 2, 3], Mode::TriangleFan),
            vec![[1, 2, 0], [2, 3, 0]]
        );
        assert_eq!(assemble(&[0, 1, 2, 3, 4, 5, 6], Mode::Triangles).len(), 2);
    }
}
