//! Steady-solve checkpoints: the Krylov iterate at a point the solve can resume from
//! exactly, with what is needed to check that a resume continues the same solve.
//!
//! Layout (`checkpoint.h5`, or `checkpoint-<axis>.h5` with `--axis all`): dataset
//! `unknowns` (f64, the solver's scaled unknowns), attributes `format` =
//! "porekit-steady-checkpoint", `version`, `iterations` (operator applications before the
//! iterate), `method` (e.g. "gmres(150)"), `tolerance` and `axis`.

use super::{atomic_write, IoError};
use hdf5::types::VarLenUnicode;
use std::path::Path;

const FORMAT: &str = "porekit-steady-checkpoint";
const VERSION: u32 = 1;

/// A resumable point of a steady solve.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// Operator applications made before `unknowns` was reached.
    pub iterations: usize,
    /// The Krylov method, as `flow.json` names it.
    pub method: String,
    pub tolerance: f64,
    /// Flow axis (0, 1, 2).
    pub axis: usize,
    /// The scaled unknowns of the iterate.
    pub unknowns: Vec<f64>,
}

/// Write `checkpoint` to `path` atomically (flushed to disk before it replaces the last one).
pub fn write_checkpoint(path: &Path, checkpoint: &Checkpoint) -> Result<(), IoError> {
    atomic_write(path, |tmp| {
        let err = |e: hdf5::Error| IoError::write(path, e);
        {
            let file = hdf5::File::create(tmp).map_err(err)?;
            let text = |s: &str| -> Result<VarLenUnicode, IoError> {
                s.parse()
                    .map_err(|e| IoError::write(path, format!("cannot store `{s}`: {e}")))
            };
            for (name, value) in [("format", FORMAT), ("method", &checkpoint.method)] {
                let value = text(value)?;
                file.new_attr::<VarLenUnicode>()
                    .create(name)
                    .and_then(|a| a.write_scalar(&value))
                    .map_err(err)?;
            }
            for (name, value) in [
                ("version", VERSION as u64),
                ("iterations", checkpoint.iterations as u64),
                ("axis", checkpoint.axis as u64),
            ] {
                file.new_attr::<u64>()
                    .create(name)
                    .and_then(|a| a.write_scalar(&value))
                    .map_err(err)?;
            }
            file.new_attr::<f64>()
                .create("tolerance")
                .and_then(|a| a.write_scalar(&checkpoint.tolerance))
                .map_err(err)?;
            file.new_dataset::<f64>()
                .shape(checkpoint.unknowns.len())
                .create("unknowns")
                .and_then(|d| d.write_raw(&checkpoint.unknowns))
                .map_err(err)?;
            file.flush().map_err(err)?;
        }
        std::fs::File::open(tmp)
            .and_then(|f| f.sync_all())
            .map_err(|e| IoError::write(path, e))
    })
}

/// Read a checkpoint written by [`write_checkpoint`].
pub fn read_checkpoint(path: &Path) -> Result<Checkpoint, IoError> {
    if !path.is_file() {
        return Err(IoError::read(path, "no such file"));
    }
    let bad = |what: &str| IoError::format(path, format!("not a porekit checkpoint: {what}"));
    let file = hdf5::File::open(path).map_err(|e| IoError::read(path, e))?;
    let text = |name: &str| -> Result<String, IoError> {
        file.attr(name)
            .and_then(|a| a.read_scalar::<VarLenUnicode>())
            .map(|s| s.as_str().to_owned())
            .map_err(|_| bad(&format!("no string attribute `{name}`")))
    };
    let number = |name: &str| -> Result<u64, IoError> {
        file.attr(name)
            .and_then(|a| a.read_scalar::<u64>())
            .map_err(|_| bad(&format!("no integer attribute `{name}`")))
    };
    if text("format")? != FORMAT {
        return Err(bad(
            "attribute `format` is not \"porekit-steady-checkpoint\"",
        ));
    }
    let version = number("version")?;
    if version != VERSION as u64 {
        return Err(IoError::format(
            path,
            format!("checkpoint version {version}; this porekit reads version {VERSION}"),
        ));
    }
    let tolerance = file
        .attr("tolerance")
        .and_then(|a| a.read_scalar::<f64>())
        .map_err(|_| bad("no attribute `tolerance`"))?;
    let unknowns = file
        .dataset("unknowns")
        .and_then(|d| d.read_raw::<f64>())
        .map_err(|_| bad("no dataset `unknowns`"))?;
    if let Some(v) = unknowns.iter().find(|v| !v.is_finite()) {
        return Err(IoError::format(path, format!("non-finite unknown {v}")));
    }
    Ok(Checkpoint {
        iterations: number("iterations")? as usize,
        method: text("method")?,
        tolerance,
        axis: number("axis")? as usize,
        unknowns,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoint_round_trips_and_refuses_other_files() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("checkpoint.h5");
        let c = Checkpoint {
            iterations: 300,
            method: "gmres(150)".into(),
            tolerance: 1e-4,
            axis: 2,
            unknowns: vec![1.0, -2.5, 3.25e-300],
        };
        write_checkpoint(&path, &c).unwrap();
        assert_eq!(read_checkpoint(&path).unwrap(), c);
        std::fs::write(&path, b"not hdf5").unwrap();
        assert!(read_checkpoint(&path).is_err());
        assert!(read_checkpoint(&dir.path().join("absent.h5")).is_err());
    }
}
