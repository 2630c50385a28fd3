//! Tangent frames for normal maps (docs/scene-conventions.md, section 3):
//! a primitive's TANGENT attribute in world space, or, without one, the
//! tangents MikkTSpace makes from the world-space triangles, normals and
//! texture coordinates, as the glTF specification asks.

use glam::{Mat4, Vec2, Vec3, Vec4};

/// World-space tangents (xyz, unit) with the bitangent's sign in w, one a
/// corner of each triangle of `tris` (vertex indices).
#[allow(clippy::too_many_arguments)]
pub(super) fn tangents(
    prim: &gltf::Primitive,
    buffers: &[Vec<u8>],
    quantized: bool,
    tris: &[[u32; 3]],
    world_pos: &[Vec3],
    normals: Option<&[Vec3]>,
    uvs: &[Vec2],
    world: Mat4,
) -> Result<Vec<[Vec4; 3]>, String> {
    // glTF: without NORMAL, tangents given are ignored (the flat normals
    // they were made for are the client's own).
    if let (Some(acc), Some(_)) = (prim.get(&gltf::Semantic::Tangents), normals) {
        let dims = gltf::accessor::Dimensions::Vec4;
        let given =
            super::quantized::attribute::<4>(&acc, "TANGENT", "TANGENT", dims, quantized, buffers)?;
        let given: Vec<Vec4> = given.into_iter().map(Vec4::from).collect();
        if given.len() != world_pos.len() {
            return Err(format!(
                "TANGENT has {} entries for {} vertices",
                given.len(),
                world_pos.len()
            ));
        }
        // Tangents are directions in the surface: they move with the
        // matrix itself (normals with its inverse transpose), and a mirror
        // turns the bitangent's handedness.
        let m = glam::Mat3::from_mat4(world);
        let sign = m.determinant().signum();
        let at = |i: u32| {
            let t = given[i as usize];
            let xyz = (m * t.truncate()).normalize_or_zero();
            if xyz.is_finite() && t.w.is_finite() {
                xyz.extend(if t.w < 0.0 { -sign } else { sign })
            } else {
                Vec4::ZERO
            }
        };
        return Ok(tris.iter().map(|t| t.map(at)).collect());
    }
    let mut g = Mikk {
        tris,
        pos: world_pos,
        normals,
        uvs,
        out: vec![[Vec4::ZERO; 3]; tris.len()],
    };
    // A failure (no triangles, degenerate texture coordinates) leaves
    // zeros: those triangles are shaded without the map.
    let _ = bevy_mikktspace::generate_tangents(&mut g);
    Ok(g.out)
}

/// The triangles as MikkTSpace reads them.
struct Mikk<'a> {
    tris: &'a [[u32; 3]],
    pos: &'a [Vec3],
    normals: Option<&'a [Vec3]>,
    uvs: &'a [Vec2],
    out: Vec<[Vec4; 3]>,
}

impl bevy_mikktspace::Geometry for Mikk<'_> {
    fn num_faces(&self) -> usize {
        self.tris.len()
    }

    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }

    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.pos[self.tris[face][vert] as usize].into()
    }

    /// The vertex normal, or the face's where the primitive has none.
    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        let [a, b, c] = self.tris[face].map(|i| self.pos[i as usize]);
        let flat = (b - a).cross(c - a).normalize_or_zero();
        match self.normals {
            Some(n) if n[self.tris[face][vert] as usize] != Vec3::ZERO => {
                n[self.tris[face][vert] as usize].into()
            }
            _ => flat.into(),
        }
    }

    /// glTF's v runs down the image and a normal map's +Y is up: MikkTSpace
    /// is given 1 - v, so that its bitangent points up the image, as the
    /// exporters (Blender's among them) that bake the maps assume.
    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        let uv = self.uvs[self.tris[face][vert] as usize];
        [uv.x, 1.0 - uv.y]
    }

    fn set_tangent(
        &mut self,
        tangent_space: Option<bevy_mikktspace::TangentSpace>,
        face: usize,
        vert: usize,
    ) {
        if let Some(t) = tangent_space {
            let v = Vec4::from(t.tangent_encoded());
            if v.is_finite() {
                self.out[face][vert] = v;
            }
        }
    }
}
