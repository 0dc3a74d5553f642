//! Scalar and vector types shared by every module, and the periodic box.
//!
//! One source serves 2D and 3D: everything numeric is generic over `const D: usize`
//! and uses `Vector<D>`; the dimension is picked at run time from the input.

use nalgebra::SVector;

/// Floating-point type of all numerics.
pub type Real = f64;

/// A point or displacement in `D` dimensions (m).
pub type Vector<const D: usize> = SVector<Real, D>;

/// A coordinate axis, as users name it (`x`, `y`, `z`) and as arrays index it (0, 1, 2).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    /// The axes in index order.
    pub const ALL: [Axis; 3] = [Axis::X, Axis::Y, Axis::Z];

    /// Parse `x|y|z` (or `0|1|2`, any case, surrounding blanks ignored).
    pub fn parse(text: &str) -> Option<Axis> {
        match text.trim().to_ascii_lowercase().as_str() {
            "x" | "0" => Some(Axis::X),
            "y" | "1" => Some(Axis::Y),
            "z" | "2" => Some(Axis::Z),
            _ => None,
        }
    }

    /// Parse an axis that must exist in `dim` dimensions.
    pub fn parse_in(text: &str, dim: usize) -> Option<Axis> {
        Axis::parse(text).filter(|a| a.index() < dim)
    }

    /// Array index: 0, 1, 2.
    pub fn index(self) -> usize {
        self as usize
    }

    /// Letter for messages and JSON.
    pub fn name(self) -> char {
        ['x', 'y', 'z'][self.index()]
    }

    /// The letters of the axes of `dim` dimensions, for messages: `x, y` or `x, y, z`.
    pub fn names_in(dim: usize) -> &'static str {
        if dim == 3 {
            "x, y, z"
        } else {
            "x, y"
        }
    }
}

impl std::fmt::Display for Axis {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.name())
    }
}

/// Axis letter of array index `axis` (0, 1, 2), for messages and JSON.
pub fn axis_name(axis: usize) -> char {
    Axis::ALL[axis].name()
}

/// Axis-aligned simulation box with per-axis periodicity.
///
/// Periodic axes wrap positions into `[min, max)` and use minimum-image displacements;
/// non-periodic axes are bounded by walls made of particles (which may lie outside the box).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Domain<const D: usize> {
    pub min: Vector<D>,
    pub max: Vector<D>,
    pub periodic: [bool; D],
}

impl<const D: usize> Domain<D> {
    pub fn new(min: Vector<D>, max: Vector<D>, periodic: [bool; D]) -> Self {
        Self { min, max, periodic }
    }

    /// Edge lengths (m).
    pub fn lengths(&self) -> Vector<D> {
        self.max - self.min
    }

    /// Volume (area in 2D) of the box (m^D).
    pub fn volume(&self) -> Real {
        self.lengths().iter().product()
    }

    /// Minimum-image displacement: shortest periodic image of `d` (valid while every periodic
    /// edge is at least twice the interaction range).
    /// Assumes `d` spans at most one period (both points inside the box).
    #[inline(always)]
    pub fn min_image(&self, mut d: Vector<D>) -> Vector<D> {
        for a in 0..D {
            if self.periodic[a] {
                let l = self.max[a] - self.min[a];
                if d[a] > 0.5 * l {
                    d[a] -= l;
                } else if d[a] < -0.5 * l {
                    d[a] += l;
                }
            }
        }
        d
    }

    /// Bring a position back into the box along its periodic axes.
    #[inline]
    pub fn wrap(&self, mut x: Vector<D>) -> Vector<D> {
        for a in 0..D {
            if self.periodic[a] {
                let l = self.max[a] - self.min[a];
                let mut t = x[a] - self.min[a];
                // Inside already for all but the particles crossing the boundary this step.
                if !(0.0..l).contains(&t) {
                    t = t.rem_euclid(l);
                    if t >= l {
                        t = 0.0; // rem_euclid may round up to l
                    }
                }
                x[a] = self.min[a] + t;
            }
        }
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_image_and_wrap_respect_periodic_axes() {
        let d = Domain::<2>::new(
            Vector::<2>::zeros(),
            Vector::<2>::new(10.0, 4.0),
            [true, false],
        );
        let m = d.min_image(Vector::<2>::new(9.0, 3.5));
        assert!((m[0] + 1.0).abs() < 1e-12 && (m[1] - 3.5).abs() < 1e-12);
        let w = d.wrap(Vector::<2>::new(-0.5, 7.0));
        assert!((w[0] - 9.5).abs() < 1e-12 && (w[1] - 7.0).abs() < 1e-12);
        assert_eq!(Axis::parse_in("z", 2), None);
        assert_eq!(Axis::parse_in(" Y", 3), Some(Axis::Y));
        assert_eq!(Axis::parse("2").map(Axis::index), Some(2));
        assert_eq!(Axis::parse("w"), None);
    }
}
