//! `UniformGrid`: a uniform, collocated grid of nodes on which the fluid
//! lives, as the particles see it (docs/methods.md §3).
//!
//! Node `(ix, iy, iz)` sits at `origin + (ix, iy, iz)·spacing` and is stored
//! at `(ix·ny + iy)·nz + iz` (x slowest). Periodic axes wrap indices modulo
//! `n`; non-periodic (wall-bounded) axes have nodes `0..n` only, and a blob's
//! support is clipped to them.

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UniformGrid {
    pub n: [usize; 3],
    pub origin: [f64; 3],
    pub spacing: [f64; 3],
    pub periodic: [bool; 3],
}

impl UniformGrid {
    /// The periodic box `[0, L)³` with `n` nodes per axis (spacing L/n).
    pub fn periodic_cube(n: usize, l: f64) -> Self {
        Self { n: [n; 3], origin: [0.0; 3], spacing: [l / n as f64; 3], periodic: [true; 3] }
    }

    /// Total number of nodes.
    pub fn len(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2]
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Volume of one cell, `Δx Δy Δz`.
    pub fn cell_volume(&self) -> f64 {
        self.spacing[0] * self.spacing[1] * self.spacing[2]
    }

    /// Flat index of a node.
    #[inline]
    pub fn index(&self, ix: usize, iy: usize, iz: usize) -> usize {
        (ix * self.n[1] + iy) * self.n[2] + iz
    }

    /// Map a possibly out-of-range node index along `axis`: wrapped on a
    /// periodic axis, `None` outside a bounded one.
    #[inline]
    pub fn resolve(&self, axis: usize, i: i64) -> Option<usize> {
        let n = self.n[axis] as i64;
        if self.periodic[axis] {
            Some(i.rem_euclid(n) as usize)
        } else if (0..n).contains(&i) {
            Some(i as usize)
        } else {
            None
        }
    }

    /// Coordinate of node `i` along `axis`.
    #[inline]
    pub fn coord(&self, axis: usize, i: i64) -> f64 {
        self.origin[axis] + i as f64 * self.spacing[axis]
    }
}
