//! The peers' transfer function, shared by the benches that render the peers' scene.

use przsweep_sweep::transfer::{ControlPoint, TransferFunction};

/// The transfer function of /work/shared/peers/README.md:
/// `0:0,0,0,0;60:0.1,0.3,1,0.004;128:1,1,1,0.01;200:1,0.5,0.1,0.03;255:1,0.1,0,0.06`.
pub fn peers_tf() -> TransferFunction {
    let rows: [(f64, [f64; 3], f64); 5] = [
        (0.0, [0.0, 0.0, 0.0], 0.0),
        (60.0, [0.1, 0.3, 1.0], 0.004),
        (128.0, [1.0, 1.0, 1.0], 0.01),
        (200.0, [1.0, 0.5, 0.1], 0.03),
        (255.0, [1.0, 0.1, 0.0], 0.06),
    ];
    TransferFunction::new(
        rows.iter()
            .map(|&(v, rgb, tau)| ControlPoint { v, rgb, tau })
            .collect(),
    )
    .expect("the peers transfer function is valid")
}
