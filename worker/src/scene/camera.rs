//! The perspective camera of docs/scene-conventions.md (section 4): at the
//! origin of its node frame, looking down local -Z, +Y up, `yfov` across the
//! full image height, pixel (0, 0) at the top left. With an aperture, a
//! thin lens (section 6b): lens samples uniform over the aperture disk,
//! sharp at `focus_distance` along the view axis.

use crate::sampling::concentric_disk;
use glam::{Mat3, Vec2, Vec3};

#[derive(Clone, Copy, Debug)]
pub struct Camera {
    pub position: Vec3,
    /// Camera-to-world rotation (columns: right, up, backward).
    pub rotation: Mat3,
    pub yfov: f32,
    /// The glTF `aspectRatio`, if given (only used to choose a default height).
    pub aspect_ratio: Option<f32>,
    /// Thin-lens aperture radius (metres); 0 = a pinhole.
    pub aperture_radius: f32,
    /// Distance of the plane in focus along the view axis (metres).
    pub focus_distance: f32,
}

/// Command-line overrides of the camera's lens, a setting of the render.
pub use sppm_proto::iteration::Lens;

impl Camera {
    /// This camera with the command line's lens settings applied.
    pub fn with_lens(&self, lens: &Lens) -> Camera {
        Camera {
            aperture_radius: lens.aperture_radius.unwrap_or(self.aperture_radius),
            focus_distance: lens.focus_distance.unwrap_or(self.focus_distance),
            ..*self
        }
    }

    /// Whether rays need a lens sample.
    #[inline]
    pub fn has_aperture(&self) -> bool {
        self.aperture_radius > 0.0
    }

    /// The primary ray through image point (x, y) of a `width` x `height`
    /// image, through lens point `lens` (unit square) when there is an
    /// aperture: origin and unit direction.
    #[inline]
    pub fn ray(&self, x: f32, y: f32, width: u32, height: u32, lens: Vec2) -> (Vec3, Vec3) {
        let (w, h) = (width as f32, height as f32);
        let tan_half = (0.5 * self.yfov).tan();
        let u = (2.0 * x / w - 1.0) * tan_half * (w / h);
        let v = (1.0 - 2.0 * y / h) * tan_half;
        let pinhole = Vec3::new(u, v, -1.0);
        if !self.has_aperture() {
            return (self.position, (self.rotation * pinhole).normalize());
        }
        // The pinhole ray meets the focal plane z = -focus at focus * (u, v, -1).
        let on_lens = (concentric_disk(lens) * self.aperture_radius).extend(0.0);
        let dir = pinhole * self.focus_distance - on_lens;
        (
            self.position + self.rotation * on_lens,
            (self.rotation * dir).normalize(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centre_ray_looks_down_minus_z_and_corners_follow_the_image_axes() {
        let cam = Camera {
            position: Vec3::new(0.0, 1.0, 3.0),
            rotation: Mat3::IDENTITY,
            yfov: 1.0,
            aspect_ratio: None,
            aperture_radius: 0.0,
            focus_distance: 1.0,
        };
        let (o, d) = cam.ray(50.0, 25.0, 100, 50, Vec2::ZERO);
        assert_eq!(o, Vec3::new(0.0, 1.0, 3.0));
        assert!((d - -Vec3::Z).length() < 1e-6);
        let (_, top_left) = cam.ray(0.0, 0.0, 100, 50, Vec2::ZERO);
        assert!(top_left.x < 0.0 && top_left.y > 0.0);
        // The vertical half-angle at the top edge is yfov / 2.
        let (_, top) = cam.ray(50.0, 0.0, 100, 50, Vec2::ZERO);
        assert!((top.y.atan2(-top.z) - 0.5).abs() < 1e-6);
    }

    /// Every lens ray through a pixel meets the focal plane at the pinhole
    /// ray's point there, and starts within the aperture.
    #[test]
    fn thin_lens_rays_converge_on_the_focal_plane() {
        let cam = Camera {
            position: Vec3::new(1.0, 2.0, 3.0),
            rotation: Mat3::from_rotation_y(0.4),
            yfov: 0.8,
            aspect_ratio: None,
            aperture_radius: 0.05,
            focus_distance: 2.5,
        };
        let pinhole = Camera {
            aperture_radius: 0.0,
            ..cam
        };
        let (po, pd) = pinhole.ray(30.0, 12.0, 64, 48, Vec2::ZERO);
        let axis = cam.rotation * -Vec3::Z;
        let focus = po + pd * (2.5 / pd.dot(axis));
        for (a, b) in [(0.1, 0.9), (0.5, 0.5), (0.95, 0.2)] {
            let (o, d) = cam.ray(30.0, 12.0, 64, 48, Vec2::new(a, b));
            assert!((o - cam.position).length() <= 0.05 + 1e-6);
            let t = (focus - o).dot(axis) / d.dot(axis);
            assert!((o + d * t - focus).length() < 1e-5);
        }
    }
}
