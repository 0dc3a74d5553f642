//! CSV tables of run histories: `history.csv` of `porekit flow` (one row per sample of a
//! Lagrangian run, or per iterate of a steady solve) and `relperm.csv` of `porekit relperm`.

use crate::io::{write_bytes_atomic, IoError};
use crate::math::Real;
use crate::solvers::flow::Sample;
use crate::solvers::steady::Progress;
use std::path::Path;

/// `history.csv` of a Lagrangian run: step, time, Darcy velocity, kinetic energy and the
/// largest relative number-density error of each sample (atomic).
pub fn write_flow_history(path: &Path, samples: &[Sample]) -> Result<(), IoError> {
    let mut text = String::from("step,time,darcy_velocity,kinetic_energy,max_density_error\n");
    for s in samples {
        text.push_str(&format!(
            "{},{:.9e},{:.9e},{:.9e},{:.6e}\n",
            s.step, s.time, s.darcy_velocity, s.kinetic_energy, s.max_density_error
        ));
    }
    write_bytes_atomic(path, text.as_bytes())
}

/// `history.csv` of a steady solve: the relative residual of each iterate and, where the
/// method forms one, its Darcy velocity and the `permeability` (m^2) it gives (atomic).
pub fn write_steady_history(
    path: &Path,
    history: &[Progress],
    permeability: impl Fn(Real) -> Real,
) -> Result<(), IoError> {
    let mut text = String::from("iteration,relative_residual,darcy_velocity,permeability_m2\n");
    for p in history {
        let (u, k) = p
            .darcy_velocity
            .map_or((String::new(), String::new()), |u| {
                (format!("{u:.9e}"), format!("{:.9e}", permeability(u)))
            });
        text.push_str(&format!("{},{:.6e},{u},{k}\n", p.iteration, p.residual));
    }
    write_bytes_atomic(path, text.as_bytes())
}

/// One row of `relperm.csv`, by wetting and non-wetting phase.
#[derive(Clone, Copy, Debug)]
pub struct RelpermRow {
    pub step: usize,
    pub time: Real,
    pub saturation_wetting: Real,
    pub kr_wetting: Real,
    pub kr_nonwetting: Real,
    /// Recovery factor of the displaced phase (displacements only).
    pub recovery: Option<Real>,
    /// Superficial velocities over the section (m/s).
    pub flux_wetting: Real,
    pub flux_nonwetting: Real,
    pub max_density_error: Real,
}

/// `relperm.csv` (atomic); the recovery column is empty where a row has none.
pub fn write_relperm_csv(path: &Path, rows: &[RelpermRow]) -> Result<(), IoError> {
    let mut text = String::from(
        "step,time,saturation_wetting,kr_wetting,kr_nonwetting,recovery,flux_wetting,flux_nonwetting,max_density_error\n",
    );
    for x in rows {
        let recovery = x.recovery.map_or(String::new(), |r| format!("{r:.6}"));
        text.push_str(&format!(
            "{},{:.9e},{:.6},{:.6e},{:.6e},{},{:.6e},{:.6e},{:.3e}\n",
            x.step,
            x.time,
            x.saturation_wetting,
            x.kr_wetting,
            x.kr_nonwetting,
            recovery,
            x.flux_wetting,
            x.flux_nonwetting,
            x.max_density_error
        ));
    }
    write_bytes_atomic(path, text.as_bytes())
}
