//! glTF node animations (section 6b): translation, rotation and scale
//! channels with LINEAR (slerp for rotations), STEP and CUBICSPLINE
//! interpolation, and the scene posed at a time within the shutter. Only a
//! scene that has animations carries any of this.

use super::light::Punctual;
use glam::{Mat4, Quat, Vec3, Vec4};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Path {
    Translation,
    Rotation,
    Scale,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interpolation {
    Linear,
    Step,
    CubicSpline,
}

/// One animated property of one node.
#[derive(Clone, Debug)]
pub struct Channel {
    pub node: usize,
    pub path: Path,
    pub interpolation: Interpolation,
    /// Key times, increasing.
    pub times: Vec<f32>,
    /// One value per key (xyz or quaternion xyzw); for CUBICSPLINE three per
    /// key: in-tangent, value, out-tangent.
    pub values: Vec<Vec4>,
}

impl Channel {
    /// The property's value at time `t` (clamped to the keys' range).
    pub fn sample(&self, t: f32) -> Vec4 {
        let n = self.times.len();
        let cubic = self.interpolation == Interpolation::CubicSpline;
        let value = |k: usize| {
            if cubic {
                self.values[3 * k + 1]
            } else {
                self.values[k]
            }
        };
        if n == 1 || t <= self.times[0] {
            return value(0);
        }
        if t >= self.times[n - 1] {
            return value(n - 1);
        }
        let k = self.times.partition_point(|&x| x <= t) - 1;
        let (t0, t1) = (self.times[k], self.times[k + 1]);
        let dt = t1 - t0;
        let u = if dt > 0.0 { (t - t0) / dt } else { 0.0 };
        let v = match self.interpolation {
            Interpolation::Step => value(k),
            Interpolation::Linear if self.path == Path::Rotation => {
                let (a, b) = (Quat::from_vec4(value(k)), Quat::from_vec4(value(k + 1)));
                Vec4::from(a.slerp(b, u))
            }
            Interpolation::Linear => value(k).lerp(value(k + 1), u),
            Interpolation::CubicSpline => {
                // glTF 2.0 Appendix C: Hermite spline with tangents scaled by dt.
                let (p0, m0) = (self.values[3 * k + 1], self.values[3 * k + 2] * dt);
                let (p1, m1) = (self.values[3 * (k + 1) + 1], self.values[3 * (k + 1)] * dt);
                let (u2, u3) = (u * u, u * u * u);
                p0 * (2.0 * u3 - 3.0 * u2 + 1.0)
                    + m0 * (u3 - 2.0 * u2 + u)
                    + p1 * (-2.0 * u3 + 3.0 * u2)
                    + m1 * (u3 - u2)
            }
        };
        if self.path == Path::Rotation {
            Vec4::from(Quat::from_vec4(v).normalize())
        } else {
            v
        }
    }
}

/// A node's rest transform and children.
#[derive(Clone, Debug)]
pub struct NodeRest {
    pub translation: Vec3,
    pub rotation: Quat,
    pub scale: Vec3,
    pub children: Vec<usize>,
}

/// What re-posing the scene needs.
#[derive(Clone, Debug, Default)]
pub struct Animated {
    pub nodes: Vec<NodeRest>,
    pub roots: Vec<usize>,
    pub channels: Vec<Channel>,
    /// Each mesh instance: its node and its range in the scene's triangles.
    pub instances: Vec<(usize, std::ops::Range<usize>)>,
    /// Node-local positions of every triangle.
    pub local_tris: Vec<[Vec3; 3]>,
    pub camera_node: Option<usize>,
    /// Punctual lights in their node's frame (at the origin, pointing down -Z).
    pub lights: Vec<(usize, Punctual)>,
}

impl Animated {
    /// World matrices of every node at time `t`.
    pub fn world_matrices(&self, t: f32) -> Vec<Mat4> {
        let mut trs: Vec<(Vec3, Quat, Vec3)> = self
            .nodes
            .iter()
            .map(|n| (n.translation, n.rotation, n.scale))
            .collect();
        for c in &self.channels {
            let v = c.sample(t);
            let e = &mut trs[c.node];
            match c.path {
                Path::Translation => e.0 = v.truncate(),
                Path::Rotation => e.1 = Quat::from_vec4(v),
                Path::Scale => e.2 = v.truncate(),
            }
        }
        let mut world = vec![Mat4::IDENTITY; self.nodes.len()];
        let mut stack: Vec<(usize, Mat4)> =
            self.roots.iter().map(|&r| (r, Mat4::IDENTITY)).collect();
        while let Some((n, parent)) = stack.pop() {
            let (t, r, s) = trs[n];
            world[n] = parent * Mat4::from_scale_rotation_translation(s, r, t);
            for &c in &self.nodes[n].children {
                stack.push((c, world[n]));
            }
        }
        world
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn channel(
        path: Path,
        interpolation: Interpolation,
        times: &[f32],
        values: &[Vec4],
    ) -> Channel {
        Channel {
            node: 0,
            path,
            interpolation,
            times: times.to_vec(),
            values: values.to_vec(),
        }
    }

    #[test]
    fn linear_step_and_clamping() {
        let v = [Vec4::new(0.0, 0.0, 0.0, 0.0), Vec4::new(2.0, 4.0, 0.0, 0.0)];
        let lin = channel(Path::Translation, Interpolation::Linear, &[1.0, 3.0], &v);
        assert_eq!(lin.sample(2.0), Vec4::new(1.0, 2.0, 0.0, 0.0));
        assert_eq!(lin.sample(0.0), v[0]);
        assert_eq!(lin.sample(9.0), v[1]);
        let step = channel(Path::Translation, Interpolation::Step, &[1.0, 3.0], &v);
        assert_eq!(step.sample(2.9), v[0]);
        assert_eq!(step.sample(3.0), v[1]);
    }

    #[test]
    fn rotations_slerp_at_constant_speed() {
        let a = Vec4::from(Quat::IDENTITY);
        let b = Vec4::from(Quat::from_rotation_y(std::f32::consts::FRAC_PI_2));
        let c = channel(Path::Rotation, Interpolation::Linear, &[0.0, 1.0], &[a, b]);
        let q = Quat::from_vec4(c.sample(0.5));
        assert!(q.angle_between(Quat::from_rotation_y(std::f32::consts::FRAC_PI_4)) < 1e-5);
    }

    /// A cubic spline with zero tangents passes through its keys with
    /// smoothstep in between; with the tangents of a straight line it is the line.
    #[test]
    fn cubic_spline_follows_appendix_c() {
        let z = Vec4::ZERO;
        let (p0, p1) = (Vec4::new(0.0, 0.0, 0.0, 0.0), Vec4::new(1.0, 0.0, 0.0, 0.0));
        let flat = channel(
            Path::Translation,
            Interpolation::CubicSpline,
            &[0.0, 2.0],
            &[z, p0, z, z, p1, z],
        );
        assert!((flat.sample(0.5).x - (3.0 * 0.0625 - 2.0 * 0.015625)).abs() < 1e-6);
        assert_eq!(flat.sample(2.0), p1);
        // Slope 0.5 per second over 2 seconds is the straight line.
        let m = Vec4::new(0.5, 0.0, 0.0, 0.0);
        let line = channel(
            Path::Translation,
            Interpolation::CubicSpline,
            &[0.0, 2.0],
            &[m, p0, m, m, p1, m],
        );
        assert!((line.sample(0.5).x - 0.25).abs() < 1e-6);
    }
}
