//! The axis matrix of a grid: where vertex `(i, j, k)` sits in the world.
//!
//! Vertex `(i, j, k)` sits at `p = A (i, j, k)`, the columns of `A` being the grid's axis
//! vectors in the RAS world frame (+x towards the subject's right, +y anterior, +z superior).
//! Without orientation in a header, `A = diag(spacing)`. Readers convert a header's frame to
//! RAS (NRRD's named spaces, NIfTI's sform or qform). The header's origin (the world position
//! of vertex `(0, 0, 0)`) is kept beside `A` for `info` and for writing the volume back out;
//! it does not change an image (the camera centres on the grid).

use std::fmt;

/// A 3x3 axis matrix, stored as its three columns (the world vectors of the i, j, k steps),
/// and the world origin of vertex `(0, 0, 0)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axes {
    /// `cols[a]` is the world vector of one step along grid axis `a`.
    pub cols: [[f64; 3]; 3],
    /// World position (RAS) of vertex `(0, 0, 0)`; not used by images.
    pub origin: [f64; 3],
}

impl Default for Axes {
    fn default() -> Self {
        Axes::diagonal([1.0; 3])
    }
}

/// `|v|` without overflow or underflow of the squares (scaled by the largest entry).
fn length(v: [f64; 3]) -> f64 {
    let m = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    let [a, b, c] = v.map(|x| x / m);
    m * (a * a + b * b + c * c).sqrt()
}

impl From<[f64; 3]> for Axes {
    /// `diag(spacing)`.
    fn from(spacing: [f64; 3]) -> Axes {
        Axes::diagonal(spacing)
    }
}

/// Why an axis matrix cannot be used.
#[derive(Debug, Clone, PartialEq)]
pub enum AxesError {
    /// An entry is NaN or infinite.
    NotFinite,
    /// A column has zero length, or the matrix is singular.
    Singular,
    /// Lengths or the determinant leave the range where products stay finite and normal.
    OutOfRange,
}

impl fmt::Display for AxesError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            AxesError::NotFinite => "has a non-finite entry",
            AxesError::Singular => "is singular (its axes do not span space)",
            AxesError::OutOfRange => {
                "has axis lengths outside [1e-30, 1e30] (or a determinant that underflows)"
            }
        })
    }
}

/// The smallest and largest axis length accepted: every product of a few lengths, pixel
/// scales and grid sizes then stays far from f64 overflow and underflow.
pub const LENGTH_RANGE: [f64; 2] = [1e-30, 1e30];

impl Axes {
    /// `diag(spacing)`.
    pub fn diagonal(spacing: [f64; 3]) -> Axes {
        let mut cols = [[0.0; 3]; 3];
        for (a, col) in cols.iter_mut().enumerate() {
            col[a] = spacing[a];
        }
        Axes::from_cols(cols)
    }

    /// The matrix whose columns are `cols`, origin zero.
    pub fn from_cols(cols: [[f64; 3]; 3]) -> Axes {
        Axes {
            cols,
            origin: [0.0; 3],
        }
    }

    /// The same matrix with origin `origin`.
    pub fn with_origin(self, origin: [f64; 3]) -> Axes {
        Axes { origin, ..self }
    }

    /// Entry `(row, col)`.
    pub fn at(&self, row: usize, col: usize) -> f64 {
        self.cols[col][row]
    }

    /// The length of each column: the world distance between neighbouring vertices per axis.
    pub fn spacing(&self) -> [f64; 3] {
        self.cols.map(length)
    }

    /// The determinant (the signed volume of one cell).
    pub fn determinant(&self) -> f64 {
        let [a, b, c] = self.cols;
        a[0] * (b[1] * c[2] - b[2] * c[1]) - b[0] * (a[1] * c[2] - a[2] * c[1])
            + c[0] * (a[1] * b[2] - a[2] * b[1])
    }

    /// Whether `A` is diagonal (no rotation, flip or shear).
    pub fn is_diagonal(&self) -> bool {
        (0..3).all(|c| (0..3).all(|r| r == c || self.cols[c][r] == 0.0))
    }

    /// Checks that `A` is finite and invertible, with lengths inside [`LENGTH_RANGE`] and a
    /// determinant that is not negligible against the product of the lengths (1e-9).
    pub fn check(&self) -> Result<(), AxesError> {
        if self
            .cols
            .iter()
            .chain([&self.origin])
            .flatten()
            .any(|v| !v.is_finite())
        {
            return Err(AxesError::NotFinite);
        }
        let len = self.spacing();
        if len.contains(&0.0) {
            return Err(AxesError::Singular);
        }
        if len
            .iter()
            .any(|&l| !(LENGTH_RANGE[0]..=LENGTH_RANGE[1]).contains(&l))
        {
            return Err(AxesError::OutOfRange);
        }
        // Normalised columns: |det| is the volume of a unit-edged parallelepiped, 1 for
        // orthogonal axes and 0 for degenerate ones.
        let unit = Axes::from_cols(std::array::from_fn(|a| self.cols[a].map(|v| v / len[a])));
        let det = unit.determinant();
        if det.is_nan() || det.abs() <= 1e-9 {
            return Err(AxesError::Singular);
        }
        Ok(())
    }

    /// `A` (and the origin) in a frame whose world coordinate `r` points the other way where
    /// `negate[r]` (row `r` negated): LPS to RAS negates x and y.
    pub fn negate_rows(&self, negate: [bool; 3]) -> Axes {
        let mut out = *self;
        for col in out.cols.iter_mut().chain(std::iter::once(&mut out.origin)) {
            for (r, v) in col.iter_mut().enumerate() {
                if negate[r] {
                    *v = -*v;
                }
            }
        }
        out
    }

    /// The orientation code: for each grid axis, the RAS letter of the world direction it
    /// points to most (`R`/`L`, `A`/`P`, `S`/`I`), e.g. `RAS` for the identity, `LPS` for
    /// `diag(-1, -1, 1)`; `oblique` when some axis is off its nearest world axis by more
    /// than 1e-6 (relative) or two axes share a world axis.
    pub fn orientation_code(&self) -> String {
        const POS: [char; 3] = ['R', 'A', 'S'];
        const NEG: [char; 3] = ['L', 'P', 'I'];
        let mut used = [false; 3];
        let mut code = String::new();
        for col in &self.cols {
            let len = (col[0] * col[0] + col[1] * col[1] + col[2] * col[2]).sqrt();
            let (r, v) = (0..3)
                .map(|r| (r, col[r]))
                .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
                .unwrap_or((0, 0.0));
            let off = (0..3)
                .filter(|&o| o != r)
                .map(|o| col[o].abs())
                .fold(0.0, f64::max);
            if used[r] || len.is_nan() || len <= 0.0 || off > 1e-6 * len {
                return "oblique".to_string();
            }
            used[r] = true;
            code.push(if v > 0.0 { POS[r] } else { NEG[r] });
        }
        code
    }

    /// Rows of the matrix, for printing: `[[a00, a01, a02], ...]`.
    pub fn rows(&self) -> [[f64; 3]; 3] {
        std::array::from_fn(|r| std::array::from_fn(|c| self.cols[c][r]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_of_common_frames() {
        assert_eq!(Axes::diagonal([1.0, 2.0, 3.0]).orientation_code(), "RAS");
        assert_eq!(Axes::diagonal([-1.0, -1.0, 1.0]).orientation_code(), "LPS");
        let swapped = Axes::from_cols([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -2.0]]);
        assert_eq!(swapped.orientation_code(), "ALI");
        let tilted = Axes::from_cols([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.2, 1.0]]);
        assert_eq!(tilted.orientation_code(), "oblique");
        let twice = Axes::from_cols([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]);
        assert_eq!(twice.orientation_code(), "oblique");
    }

    #[test]
    fn check_refuses_bad_matrices() {
        assert_eq!(Axes::diagonal([1.0, 0.5, 2.0]).check(), Ok(()));
        let sheared = Axes::from_cols([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.3, 1.0]]);
        assert_eq!(sheared.check(), Ok(()));
        assert_eq!(
            Axes::diagonal([1.0, f64::NAN, 1.0]).check(),
            Err(AxesError::NotFinite)
        );
        assert_eq!(
            Axes::diagonal([1.0, 0.0, 1.0]).check(),
            Err(AxesError::Singular)
        );
        let flat = Axes::from_cols([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]]);
        assert_eq!(flat.check(), Err(AxesError::Singular));
        assert_eq!(
            Axes::diagonal([1e160, 1e160, 1e160]).check(),
            Err(AxesError::OutOfRange)
        );
        assert_eq!(
            Axes::diagonal([1e-300, 1.0, 1.0]).check(),
            Err(AxesError::OutOfRange)
        );
    }

    #[test]
    fn lps_to_ras_negates_x_and_y() {
        let a = Axes::diagonal([2.0, 3.0, 4.0]).negate_rows([true, true, false]);
        assert_eq!(a, Axes::diagonal([-2.0, -3.0, 4.0]));
        assert_eq!(a.spacing(), [2.0, 3.0, 4.0]);
        assert!((a.determinant() - 24.0).abs() < 1e-12);
    }
}
