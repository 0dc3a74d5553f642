//! Array containers without axes of their own: numpy `.npy` files and HDF5 / NetCDF-4
//! datasets. Their axes map to x, y, z by [`ArrayAxes`] (default: axis 0 is x, porespy's
//! `im[x, y, z]`), whatever their memory order (C or Fortran).

use super::raw::{ArrayAxes, Flat};
use super::IoError;
use crate::volume::Voxels;
use std::path::Path;

/// Read a `.npy` file of bool, integer or float samples with 2 or 3 axes.
pub(super) fn read_npy(path: &Path, axes: ArrayAxes) -> Result<(Voxels, usize), IoError> {
    use npyz::{DType, Order, TypeChar};
    let bytes = std::fs::read(path).map_err(|e| IoError::read(path, e))?;
    let npy = npyz::NpyFile::new(&bytes[..])
        .map_err(|e| IoError::read(path, format!("not a .npy file ({e})")))?;
    let shape: Vec<usize> = npy.shape().iter().map(|&n| n as usize).collect();
    let f_order = npy.order() == Order::Fortran;
    let DType::Plain(ty) = npy.dtype() else {
        return Err(IoError::format(
            path,
            "structured or sub-array dtype: expected a plain bool, integer or float array",
        ));
    };
    let read = |e: std::io::Error| IoError::read(path, format!("array data: {e}"));
    let n: usize = shape.iter().product();
    let samples = match (ty.type_char(), ty.size_field()) {
        // npyz has no bool reader; a bool array's data are its last n bytes (0 or 1 each).
        (TypeChar::Bool, 1) => {
            if bytes.len() < n {
                return Err(IoError::read(path, "array data are truncated"));
            }
            Flat::Bool(bytes[bytes.len() - n..].iter().map(|&b| b != 0).collect())
        }
        (TypeChar::Uint, 1) => Flat::U8(npy.into_vec().map_err(read)?),
        (TypeChar::Uint, 2) => Flat::U16(npy.into_vec().map_err(read)?),
        (TypeChar::Uint, 4) => Flat::U32(npy.into_vec().map_err(read)?),
        (TypeChar::Uint, 8) => Flat::U64(npy.into_vec().map_err(read)?),
        (TypeChar::Int, 1) => Flat::I8(npy.into_vec().map_err(read)?),
        (TypeChar::Int, 2) => Flat::I16(npy.into_vec().map_err(read)?),
        (TypeChar::Int, 4) => Flat::I32(npy.into_vec().map_err(read)?),
        (TypeChar::Int, 8) => Flat::I64(npy.into_vec().map_err(read)?),
        (TypeChar::Float, 4) => Flat::F32(npy.into_vec().map_err(read)?),
        (TypeChar::Float, 8) => Flat::F64(npy.into_vec().map_err(read)?),
        _ => {
            return Err(IoError::format(
                path,
                format!("dtype `{ty}` is not supported: expected bool, integer or float"),
            ))
        }
    };
    samples.into_array(&shape, f_order, axes, path)
}

/// File extensions of HDF5-based files (NetCDF-4 included).
pub(super) const HDF5_EXTENSIONS: [&str; 5] = ["h5", "hdf5", "hdf", "nc", "nc4"];

/// Read a dataset of an HDF5 or NetCDF-4 file: `dataset`, or the file's only dataset with 2 or
/// 3 axes. `shown` is the path as the user gave it.
pub(super) fn read_hdf5(
    file: &Path,
    dataset: Option<&str>,
    shown: &Path,
    axes: ArrayAxes,
) -> Result<(Voxels, usize), IoError> {
    use hdf5::types::{FloatSize, IntSize, TypeDescriptor as T};
    if dataset.is_some_and(|d| d.trim().is_empty()) {
        return Err(IoError::format(
            shown,
            "no dataset after `:` (expected FILE.h5:/path/to/dataset)",
        ));
    }
    if !file.is_file() {
        return Err(IoError::read(file, "no such file"));
    }
    let h5 = hdf5::File::open(file)
        .map_err(|e| IoError::read(file, format!("not an HDF5 file ({e})")))?;
    let name = match dataset {
        Some(d) => d.to_string(),
        None => only_volume(&h5, file)?,
    };
    let ds = h5
        .dataset(&name)
        .map_err(|e| IoError::format(file, format!("no dataset `{name}` ({e})")))?;
    let shape = ds.shape();
    let dtype = ds
        .dtype()
        .and_then(|t| t.to_descriptor())
        .map_err(|e| IoError::format(file, format!("dataset `{name}`: unreadable type ({e})")))?;
    let read = |e: hdf5::Error| IoError::read(file, format!("dataset `{name}`: {e}"));
    let samples = match dtype {
        T::Boolean => Flat::Bool(ds.read_raw().map_err(read)?),
        T::Unsigned(IntSize::U1) => Flat::U8(ds.read_raw().map_err(read)?),
        T::Unsigned(IntSize::U2) => Flat::U16(ds.read_raw().map_err(read)?),
        T::Unsigned(IntSize::U4) => Flat::U32(ds.read_raw().map_err(read)?),
        T::Unsigned(IntSize::U8) => Flat::U64(ds.read_raw().map_err(read)?),
        T::Integer(IntSize::U1) => Flat::I8(ds.read_raw().map_err(read)?),
        T::Integer(IntSize::U2) => Flat::I16(ds.read_raw().map_err(read)?),
        T::Integer(IntSize::U4) => Flat::I32(ds.read_raw().map_err(read)?),
        T::Integer(IntSize::U8) => Flat::I64(ds.read_raw().map_err(read)?),
        T::Float(FloatSize::U4) => Flat::F32(ds.read_raw().map_err(read)?),
        T::Float(FloatSize::U8) => Flat::F64(ds.read_raw().map_err(read)?),
        other => {
            return Err(IoError::format(
                file,
                format!("dataset `{name}` has type {other}, expected bool, an integer or a float"),
            ))
        }
    };
    // HDF5 stores C order.
    samples
        .into_array(&shape, false, axes, file)
        .map_err(|e| IoError::format(file, format!("dataset `{name}`: {}", message(&e))))
}

fn message(e: &IoError) -> String {
    match e {
        IoError::Read { message, .. }
        | IoError::Write { message, .. }
        | IoError::Format { message, .. } => message.clone(),
    }
}

/// The path of the one dataset with 2 or 3 axes in the file (for `file.h5` without `:/path`).
fn only_volume(h5: &hdf5::File, file: &Path) -> Result<String, IoError> {
    let mut found = Vec::new();
    let mut groups = vec![h5.as_group().map_err(|e| IoError::read(file, e))?];
    while let Some(group) = groups.pop() {
        for ds in group.datasets().map_err(|e| IoError::read(file, e))? {
            if (2..=3).contains(&ds.ndim()) {
                found.push(ds.name());
            }
        }
        groups.extend(group.groups().map_err(|e| IoError::read(file, e))?);
    }
    found.sort();
    match found.as_slice() {
        [one] => Ok(one.clone()),
        [] => Err(IoError::format(
            file,
            "holds no dataset with 2 or 3 axes (an image needs FILE.h5:/path/to/dataset)",
        )),
        many => Err(IoError::format(
            file,
            format!(
                "holds several datasets with 2 or 3 axes ({}): name one as FILE:/path",
                many.join(", ")
            ),
        )),
    }
}
