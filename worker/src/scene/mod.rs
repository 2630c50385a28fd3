//! A scene ready for tracing, built from glTF 2.0 exactly as the scene
//! conventions say: world-space triangles, their materials, the lights, the
//! camera. Loading lives in [`load`]; materials in [`material`]; light
//! sampling in [`light`].

mod alpha;
pub mod animation;
pub mod camera;
pub mod light;
mod load;
pub mod material;
mod pose;
pub mod texture;

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_authored;

pub use camera::Camera;
pub use light::{LightSample, Lights};
pub use load::SceneError;
pub use material::{Material, MaterialKind};

use crate::geometry::{Accel, Hit};
use glam::{Vec2, Vec3};
use texture::{Texture, Uvs};

/// Everything the integrators need, immutable once loaded.
pub struct Scene {
    /// The file name, for messages.
    pub name: String,
    /// World-space vertices of every triangle, in traversal order.
    pub tris: Vec<[Vec3; 3]>,
    /// Unit geometric normal of every triangle ((p1 - p0) x (p2 - p0)).
    pub normals: Vec<Vec3>,
    pub tri_material: Vec<u32>,
    /// TEXCOORD_0 and TEXCOORD_1 of each triangle's vertices; a set's list
    /// is empty unless some material's textures read that set.
    pub tri_uv: [Vec<[Vec2; 3]>; 2],
    /// Unit shading normals (NORMAL) of each triangle's vertices, in world
    /// space; empty unless some primitive has them. A triangle without
    /// them holds zeros, which `shading_normal_at` reads as "use `ng`".
    pub tri_ns: Vec<[Vec3; 3]>,
    /// World-space tangents (xyz) and bitangent signs (w) of each
    /// triangle's corners, for normal maps; empty unless some primitive is
    /// normal-mapped, zeros for a triangle that is not.
    pub tri_tangents: Vec<[glam::Vec4; 3]>,
    pub materials: Vec<Material>,
    /// Whether some material is cut by its alpha (MASK or BLEND): only
    /// then do rays test coverage ([`Scene::intersect`]).
    pub cutouts: bool,
    /// Whether some solid dielectric absorbs ([`Scene::transmittance`]).
    pub absorbing: bool,
    pub textures: std::sync::Arc<Vec<Texture>>,
    pub lights: Lights,
    pub camera: Camera,
    pub accel: Accel,
    /// Axis-aligned bounds of all triangles.
    pub bounds: (Vec3, Vec3),
    /// What was ignored or odd, one sentence each.
    pub warnings: Vec<String>,
    /// Node animations, only when the scene has any.
    pub animation: Option<std::sync::Arc<animation::Animated>>,
}

/// The surface at a ray's hit, in world space.
#[derive(Clone, Copy, Debug)]
pub struct SurfacePoint {
    pub p: Vec3,
    /// Geometric normal of the front side.
    pub ng: Vec3,
    /// Shading normal: the vertex normals interpolated, turned to `ng`'s
    /// side; `ng` itself (the same bits) on a triangle without them.
    pub ns: Vec3,
    pub uv: Uvs,
    pub tri: u32,
    /// The hit's barycentrics (b1, b2) in `tri`.
    pub b: [f32; 2],
    /// How far to offset new rays from `p` (see `geometry::offset_scale`).
    pub offset: f32,
}

impl Scene {
    /// Loads a scene from its bundle (the glTF and every file it names).
    pub fn from_bundle(bundle: &sppm_proto::pb::SceneBundle) -> Result<Scene, SceneError> {
        load::load(bundle)
    }

    /// The bytes it holds, about: its triangle arrays, BVH and decoded
    /// images (each once, however many textures share it), what a cache of
    /// scenes counts against its budget.
    pub fn approx_bytes(&self) -> usize {
        use std::mem::size_of_val;
        let mut images: Vec<*const [u8; 4]> = Vec::new();
        let mut texels = 0;
        for t in self.textures.iter() {
            let p = t.rgba.as_ptr();
            if !images.contains(&p) {
                images.push(p);
                texels += size_of_val(&t.rgba[..]);
            }
        }
        let animated = self
            .animation
            .as_ref()
            .map_or(0, |a| size_of_val(&a.local_tris[..]));
        size_of_val(&self.tris[..])
            + size_of_val(&self.normals[..])
            + size_of_val(&self.tri_material[..])
            + size_of_val(&self.tri_uv[0][..])
            + size_of_val(&self.tri_uv[1][..])
            + size_of_val(&self.tri_ns[..])
            + size_of_val(&self.tri_tangents[..])
            + size_of_val(&self.lights.emitter_of_tri[..])
            + self.accel.approx_bytes()
            + texels
            + animated
    }

    /// Reads a glTF file and the files it refers to, then loads it.
    pub fn open(path: &std::path::Path) -> Result<Scene, SceneError> {
        Scene::from_bundle(&sppm_proto::pb::SceneBundle::from_path(path)?)
    }

    /// The surface point of a hit; position from the barycentrics, so its
    /// error is that of the triangle's vertices, not of `o + t d`.
    #[inline]
    pub fn surface(&self, hit: &Hit) -> SurfacePoint {
        let i = hit.tri as usize;
        let t = &self.tris[i];
        let b0 = 1.0 - hit.b1 - hit.b2;
        let p = t[0] * b0 + t[1] * hit.b1 + t[2] * hit.b2;
        let uv = self.uv_at(hit.tri, hit.b1, hit.b2);
        let ng = self.normals[i];
        let ns = match self.tri_tangents.get(i) {
            Some(t) if t[0] != glam::Vec4::ZERO => self.mapped_normal(hit, t, ng, uv),
            _ => self.shading_normal_at(hit.tri, hit.b1, hit.b2, ng),
        };
        SurfacePoint {
            p,
            ng,
            ns,
            uv,
            tri: hit.tri,
            b: [hit.b1, hit.b2],
            offset: crate::geometry::offset_scale(p, t),
        }
    }

    /// Where a shadow ray from `sp` towards `wi` starts, before the usual
    /// offset: on a triangle with vertex normals, the hit lifted onto the
    /// smooth surface they describe (Hanika 2021, "Hacking the Shadow
    /// Terminator", Ray Tracing Gems II, chapter 4): each vertex's tangent
    /// plane bounds the point from below, and the three lifts are blended
    /// by the barycentrics. Near the terminator the smooth shading still
    /// sees a light that the flat facet's neighbours hide; from the lifted
    /// point the shadow ray clears them. Only where the surface bulges
    /// (each lift is `max(0, ...)`, so flat and concave parts stay) and the
    /// light is on the side the vertex normals face; `sp.p` otherwise.
    #[inline]
    pub fn shadow_origin(&self, sp: &SurfacePoint, wi: Vec3) -> Vec3 {
        let Some(n) = self.tri_ns.get(sp.tri as usize) else {
            return sp.p;
        };
        let [b1, b2] = sp.b;
        let b = [1.0 - b1 - b2, b1, b2];
        let interpolated = n[0] * b[0] + n[1] * b[1] + n[2] * b[2];
        if n[0] == Vec3::ZERO || !(interpolated.dot(wi) > 0.0) {
            return sp.p;
        }
        let t = &self.tris[sp.tri as usize];
        let mut lift = Vec3::ZERO;
        for i in 0..3 {
            // Below vertex i's tangent plane by -min(0, (p - p_i) . n_i).
            let below = (sp.p - t[i]).dot(n[i]).min(0.0);
            lift -= n[i] * (below * b[i]);
        }
        let q = sp.p + lift;
        if q.is_finite() { q } else { sp.p }
    }

    /// The vertex normals of a triangle interpolated at barycentrics (b1,
    /// b2) and normalized, on the side of its geometric normal `ng`; `ng`
    /// where the triangle has none or they cancel out (a normal that is
    /// not finite, or zero).
    #[inline]
    pub fn shading_normal_at(&self, tri: u32, b1: f32, b2: f32, ng: Vec3) -> Vec3 {
        let Some(n) = self.tri_ns.get(tri as usize) else {
            return ng;
        };
        let ns = (n[0] * (1.0 - b1 - b2) + n[1] * b1 + n[2] * b2).normalize_or_zero();
        if ns == Vec3::ZERO || ns == ng {
            ng
        } else if ns.dot(ng) < 0.0 {
            -ns
        } else {
            ns
        }
    }

    /// The normal map's normal at a hit (glTF 3.9.3): the texel's tangent-
    /// space vector (2 c - 1, x and y times the map's scale) in the frame
    /// of the interpolated tangent, bitangent cross(n, t) w and vertex
    /// normal n (the facet's where there are none), turned to `ng`'s side.
    fn mapped_normal(&self, hit: &Hit, t: &[glam::Vec4; 3], ng: Vec3, uv: Uvs) -> Vec3 {
        let m = self.material_of(hit.tri);
        let Some(tex) = &m.normal_tex else {
            return self.shading_normal_at(hit.tri, hit.b1, hit.b2, ng);
        };
        let (b0, b1, b2) = (1.0 - hit.b1 - hit.b2, hit.b1, hit.b2);
        let n = match self.tri_ns.get(hit.tri as usize) {
            Some(v) => (v[0] * b0 + v[1] * b1 + v[2] * b2).normalize_or_zero(),
            None => Vec3::ZERO,
        };
        let n = if n == Vec3::ZERO { ng } else { n };
        let tangent = (t[0] * b0 + t[1] * b1 + t[2] * b2).truncate();
        // Gram–Schmidt: the interpolated tangent made normal to n.
        let tangent = (tangent - n * n.dot(tangent)).normalize_or_zero();
        if tangent == Vec3::ZERO {
            return self.shading_normal_at(hit.tri, hit.b1, hit.b2, ng);
        }
        let bitangent = n.cross(tangent) * t[0].w.signum();
        let c = self.textures[tex.texture as usize]
            .lookup(tex.uv(uv), texture::Encoding::Linear)
            .truncate()
            * 2.0
            - Vec3::ONE;
        let mapped =
            (tangent * (c.x * m.normal_scale) + bitangent * (c.y * m.normal_scale) + n * c.z)
                .normalize_or_zero();
        if !mapped.is_finite() || mapped == Vec3::ZERO {
            ng
        } else if mapped.dot(ng) < 0.0 {
            -mapped
        } else {
            mapped
        }
    }

    /// Both texture coordinate sets at barycentrics (b1, b2) of a triangle;
    /// zero for a set no texture reads, which the scene does not store.
    #[inline]
    pub fn uv_at(&self, tri: u32, b1: f32, b2: f32) -> Uvs {
        self.tri_uv
            .each_ref()
            .map(|set| match set.get(tri as usize) {
                Some(w) => w[0] * (1.0 - b1 - b2) + w[1] * b1 + w[2] * b2,
                None => Vec2::ZERO,
            })
    }

    #[inline]
    pub fn material_of(&self, tri: u32) -> &Material {
        &self.materials[self.tri_material[tri as usize] as usize]
    }

    /// Radius of the bounding sphere of the scene.
    pub fn radius(&self) -> f32 {
        0.5 * (self.bounds.1 - self.bounds.0).length()
    }

    pub fn centre(&self) -> Vec3 {
        0.5 * (self.bounds.0 + self.bounds.1)
    }
}
