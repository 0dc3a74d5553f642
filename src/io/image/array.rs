//! Array containers without axes of their own: numpy `.npy` files and HDF5 / NetCDF-4
//! datasets. Their axes map to x, y, z by [`ArrayAxes`] (default: axis 0 is x, porespy's
//! `im[x, y, z]`), whatever their memory order (C or Fortran).

use super::raw::{ArrayAxes, Flat};
use super::{IoError, SizeLimit};
use crate::volume::{SampleType, Voxels};
use std::path::Path;

/// The length of a `.npy` file's header text as its preamble states it, checked against the
/// file: npyz allocates that length before reading it, so a preamble claiming 4 GiB in a file
/// of 12 bytes is refused here.
fn npy_header_fits(bytes: &[u8], path: &Path) -> Result<(), IoError> {
    let bad = |m: &str| IoError::read(path, format!("not a .npy file ({m})"));
    if bytes.len() < 10 || !bytes.starts_with(b"\x93NUMPY") {
        return Err(bad("no \\x93NUMPY magic"));
    }
    let (start, len) = match bytes[6] {
        1 => (10, u16::from_le_bytes([bytes[8], bytes[9]]) as u64),
        2 | 3 if bytes.len() >= 12 => (
            12,
            u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as u64,
        ),
        2 | 3 => return Err(bad("truncated preamble")),
        v => return Err(bad(&format!("format version {v}"))),
    };
    if start + len > bytes.len() as u64 {
        return Err(bad(&format!(
            "the header is {len} bytes, but the file holds {}",
            bytes.len()
        )));
    }
    Ok(())
}

/// The sample type porekit reads a numpy or HDF5 type as (`kind`: b, u, i or f; `size` in
/// bytes).
fn array_sample_type(kind: char, size: u64) -> Option<SampleType> {
    Some(match (kind, size) {
        ('b', 1) => SampleType::Bool,
        ('u', 1) => SampleType::U8,
        ('u', 2) => SampleType::U16,
        ('u', 4) => SampleType::U32,
        ('u', 8) => SampleType::U64,
        ('i', 1) => SampleType::I8,
        ('i', 2) => SampleType::I16,
        ('i', 4) => SampleType::I32,
        ('i', 8) => SampleType::I64,
        ('f', 4) => SampleType::F32,
        ('f', 8) => SampleType::F64,
        _ => return None,
    })
}

/// Refuse a `.npy` array past `limit` from its header alone (when its dtype is one porekit
/// reads and its shape has 2 or 3 axes; the full read reports the others).
fn npy_size_fits(
    npy: &npyz::NpyFile<&[u8]>,
    path: &Path,
    axes: ArrayAxes,
    limit: &SizeLimit,
) -> Result<(), IoError> {
    let npyz::DType::Plain(ty) = npy.dtype() else {
        return Ok(());
    };
    let Some(sample_type) = array_sample_type(npy_kind(&ty), ty.size_field()) else {
        return Ok(());
    };
    let shape = npy.shape();
    if !(2..=3).contains(&shape.len()) {
        return Ok(());
    }
    let dims: Vec<u64> = match axes {
        ArrayAxes::Xyz => shape.to_vec(),
        ArrayAxes::Zyx => shape.iter().rev().copied().collect(),
    };
    limit
        .check_volume(path, &dims, sample_type, None)
        .map(|_| ())
}

/// `b`, `u`, `i` or `f` for numpy's type characters porekit reads, else `?`.
fn npy_kind(ty: &npyz::TypeStr) -> char {
    use npyz::TypeChar;
    match ty.type_char() {
        TypeChar::Bool => 'b',
        TypeChar::Uint => 'u',
        TypeChar::Int => 'i',
        TypeChar::Float => 'f',
        _ => '?',
    }
}

/// Read a `.npy` file of bool, integer or float samples with 2 or 3 axes.
pub(super) fn read_npy(
    path: &Path,
    axes: ArrayAxes,
    limit: &SizeLimit,
) -> Result<(Voxels, usize), IoError> {
    use npyz::{DType, Order, TypeChar};
    // The header first, from the file's first bytes (its length is checked against the whole
    // file's below: npyz allocates it before reading it).
    let head = limit.read_head(path)?;
    if npy_header_fits(&head, path).is_ok() {
        if let Ok(npy) = npyz::NpyFile::new(&head[..]) {
            npy_size_fits(&npy, path, axes, limit)?;
        }
    }
    let bytes = limit.read_file(path)?;
    npy_header_fits(&bytes, path)?;
    let npy = npyz::NpyFile::new(&bytes[..])
        .map_err(|e| IoError::read(path, format!("not a .npy file ({e})")))?;
    let shape64 = npy.shape().to_vec();
    let f_order = npy.order() == Order::Fortran;
    let DType::Plain(ty) = npy.dtype() else {
        return Err(IoError::format(
            path,
            "structured or sub-array dtype: expected a plain bool, integer or float array",
        ));
    };
    let Some(sample_type) = array_sample_type(npy_kind(&ty), ty.size_field()) else {
        return Err(IoError::format(
            path,
            format!("dtype `{ty}` is not supported: expected bool, integer or float"),
        ));
    };
    if !(2..=3).contains(&shape64.len()) || shape64.contains(&0) {
        return Err(IoError::format(
            path,
            format!("array has shape {shape64:?}, expected 2 or 3 non-zero sizes"),
        ));
    }
    let dims = match axes {
        ArrayAxes::Xyz => shape64.clone(),
        ArrayAxes::Zyx => shape64.iter().rev().copied().collect(),
    };
    let need = limit.check_volume(path, &dims, sample_type, None)?;
    if need > bytes.len() {
        return Err(IoError::read(
            path,
            format!(
                "array data are truncated: shape {shape64:?} of {sample_type} needs {need} bytes, \
                 the file holds {}",
                bytes.len()
            ),
        ));
    }
    let shape: Vec<usize> = shape64.iter().map(|&n| n as usize).collect();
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
    limit: &SizeLimit,
) -> Result<(Voxels, usize), IoError> {
    crate::io::crash_guard::reading(file, || {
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
        let dtype = ds.dtype().and_then(|t| t.to_descriptor()).map_err(|e| {
            IoError::format(file, format!("dataset `{name}`: unreadable type ({e})"))
        })?;
        let kind_size = match &dtype {
            T::Boolean => Some(('b', 1)),
            T::Unsigned(size) => Some(('u', *size as u64)),
            T::Integer(size) => Some(('i', *size as u64)),
            T::Float(size) => Some(('f', *size as u64)),
            _ => None,
        };
        let in_dataset =
            |e: IoError| IoError::format(file, format!("dataset `{name}`: {}", message(&e)));
        if !(2..=3).contains(&shape.len()) || shape.contains(&0) {
            return Err(in_dataset(IoError::format(
                file,
                format!("array has shape {shape:?}, expected 2 or 3 non-zero sizes"),
            )));
        }
        if let Some(ty) = kind_size.and_then(|(k, n)| array_sample_type(k, n)) {
            let dims: Vec<u64> = match axes {
                ArrayAxes::Xyz => shape.iter().map(|&n| n as u64).collect(),
                ArrayAxes::Zyx => shape.iter().rev().map(|&n| n as u64).collect(),
            };
            limit
                .check_volume(file, &dims, ty, None)
                .map_err(in_dataset)?;
        }
        crate::io::scene_file::check_storage(&ds, file, &name, None)?;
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
                    format!(
                        "dataset `{name}` has type {other}, expected bool, an integer or a float"
                    ),
                ))
            }
        };
        // HDF5 stores C order.
        samples
            .into_array(&shape, false, axes, file)
            .map_err(|e| IoError::format(file, format!("dataset `{name}`: {}", message(&e))))
    })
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
