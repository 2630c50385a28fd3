//! The perspective camera of the scene conventions (section 4): at the
//! origin of its node frame, looking down local -Z, +Y up, `yfov` across the
//! full image height, pixel (0, 0) at the top left.

use glam::{Mat3, Vec3};

#[derive(Clone, Copy, Debug)]
pub struct Camera {
    pub position: Vec3,
    /// Camera-to-world rotation (columns: right, up, backward).
    pub rotation: Mat3,
    pub yfov: f32,
    /// The glTF `aspectRatio`, if given (only used to choose a default height).
    pub aspect_ratio: Option<f32>,
}

impl Camera {
    /// The primary ray through image point (x, y) of a `width` x `height`
    /// image: origin and unit direction.
    #[inline]
    pub fn ray(&self, x: f32, y: f32, width: u32, height: u32) -> (Vec3, Vec3) {
        let (w, h) = (width as f32, height as f32);
        let tan_half = (0.5 * self.yfov).tan();
        let u = (2.0 * x / w - 1.0) * tan_half * (w / h);
        let v = (1.0 - 2.0 * y / h) * tan_half;
        let dir = (self.rotation * Vec3::new(u, v, -1.0)).normalize();
        (self.position, dir)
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
        };
        let (o, d) = cam.ray(50.0, 25.0, 100, 50);
        assert_eq!(o, Vec3::new(0.0, 1.0, 3.0));
        assert!((d - -Vec3::Z).length() < 1e-6);
        let (_, top_left) = cam.ray(0.0, 0.0, 100, 50);
        assert!(top_left.x < 0.0 && top_left.y > 0.0);
        // The vertical half-angle at the top edge is yfov / 2.
        let (_, top) = cam.ray(50.0, 0.0, 100, 50);
        assert!((top.y.atan2(-top.z) - 0.5).abs() < 1e-6);
    }
}
