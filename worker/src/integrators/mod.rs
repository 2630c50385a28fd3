//! Light transport algorithms. Each folder is one integrator; they share
//! the tile interface below.

pub mod pt;

/// A rectangle of pixels [x0, x1) x [y0, y1) of a `width` x `height` image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Tile {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl Tile {
    pub fn pixel_count(&self) -> usize {
        ((self.x1 - self.x0) * (self.y1 - self.y0)) as usize
    }
}
