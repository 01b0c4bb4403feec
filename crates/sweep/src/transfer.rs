//! The transfer function: piecewise-linear colour and extinction over the scalar (SPEC.md section 3).

/// One control point: scalar value, colour in [0, 1], extinction per world unit (>= 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlPoint {
    /// Scalar value.
    pub v: f64,
    /// Colour (r, g, b) in [0, 1].
    pub rgb: [f64; 3],
    /// Extinction coefficient per world unit.
    pub tau: f64,
}

/// Control points sorted by strictly increasing value; linear between them, zero outside.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferFunction {
    points: Vec<ControlPoint>,
}
