//! VTK ImageData (`.vti`, as porespy's `to_vtk`, pyvista and ParaView write it), read with
//! vtkio, except raw appended data (pyevtk's, so porespy's), which vtkio does not read and
//! [`read_raw_appended`] does. The voxels are the first one-component cell array, else the first one-component
//! point array (then each point is a voxel); VTK stores x fastest. `Spacing` is the voxel
//! size (see [`super::unitless_spacing`]).

use super::raw::{decode, Endian, Flat};
use super::{unitless_spacing, IoError};
use crate::info;
use crate::volume::SampleType;
use crate::volume::{VoxelSize, Voxels};
use std::path::Path;
use vtkio::model::{Attribute, DataSet, Extent, IOBuffer};

pub(super) fn read_vti(path: &Path) -> Result<(Voxels, usize, Option<VoxelSize>), IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::read(path, e))?;
    if let Some(at) = find(&bytes, b"<AppendedData encoding=\"raw\"") {
        return read_raw_appended(&bytes, at, path);
    }
    let mut vtk = vtkio::Vtk::parse_xml(&bytes[..])
        .map_err(|e| IoError::read(path, format!("not a readable VTK file ({e})")))?;
    vtk.load_all_pieces()
        .map_err(|e| IoError::read(path, format!("cannot load the pieces ({e})")))?;
    let DataSet::ImageData {
        extent,
        spacing,
        pieces,
        ..
    } = vtk.data
    else {
        return Err(IoError::format(
            path,
            "not VTK ImageData (a .vti image needs <ImageData>)",
        ));
    };
    let points = match &extent {
        Extent::Ranges(r) => r.clone().map(|r| (r.end() - r.start() + 1).max(1) as usize),
        Extent::Dims(d) => d.map(|n| n.max(1) as usize),
    };
    let [piece] = pieces.as_slice() else {
        return Err(IoError::format(
            path,
            format!("holds {} pieces, expected one", pieces.len()),
        ));
    };
    let piece = piece
        .load_piece_data(None)
        .map_err(|e| IoError::read(path, format!("piece data: {e}")))?;
    let scalar = |attrs: &[Attribute]| {
        attrs.iter().find_map(|a| match a {
            Attribute::DataArray(d) if d.num_comp() == 1 => Some((d.name.clone(), d.data.clone())),
            _ => None,
        })
    };
    let (name, data, shape, at) = if let Some((n, d)) = scalar(&piece.data.cell) {
        // A degenerate axis (one point) still holds one layer of cells.
        (n, d, points.map(|p| (p - 1).max(1)), "cell")
    } else if let Some((n, d)) = scalar(&piece.data.point) {
        (n, d, points, "point")
    } else {
        return Err(IoError::format(
            path,
            "holds no one-component cell or point data array to read as the image",
        ));
    };
    info!("{}: {at} data array `{name}`", path.display());
    let samples = match data {
        IOBuffer::U8(v) => Flat::U8(v),
        IOBuffer::I8(v) => Flat::I8(v),
        IOBuffer::U16(v) => Flat::U16(v),
        IOBuffer::I16(v) => Flat::I16(v),
        IOBuffer::U32(v) => Flat::U32(v),
        IOBuffer::I32(v) => Flat::I32(v),
        IOBuffer::U64(v) => Flat::U64(v),
        IOBuffer::I64(v) => Flat::I64(v),
        IOBuffer::F32(v) => Flat::F32(v),
        IOBuffer::F64(v) => Flat::F64(v),
        IOBuffer::Bit(_) => {
            return Err(IoError::format(
                path,
                format!("array `{name}` is of VTK type Bit: expected an integer or float type"),
            ))
        }
    };
    let voxels = samples
        .into_x_fastest(shape, path)
        .map_err(|e| IoError::format(path, format!("array `{name}`: {e}")))?;
    let dim = if shape[2] == 1 { 2 } else { 3 };
    // vtkio reads Spacing as f32: its shortest decimal form is the value the writer meant.
    let spacing = spacing.map(|s| s.to_string().parse::<f64>().unwrap_or(s as f64));
    Ok((voxels, dim, unitless_spacing(spacing, dim, "VTI Spacing")))
}

fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    haystack.windows(needle.len()).position(|w| w == needle)
}

/// The value of `name="..."` in the XML element text `tag`.
fn attribute<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = tag.find(&key)? + key.len();
    let len = tag[start..].find('"')?;
    Some(&tag[start..start + len])
}

/// The text of the first element `<name ...>` in `xml`.
fn element<'a>(xml: &'a str, name: &str) -> Option<&'a str> {
    let start = xml.find(&format!("<{name} "))?;
    let len = xml[start..].find('>')?;
    Some(&xml[start..start + len])
}

/// An uncompressed ImageData file whose arrays sit in `<AppendedData encoding="raw">` after
/// a `_`: each array is a byte count (`header_type`) followed by its samples.
fn read_raw_appended(
    bytes: &[u8],
    appended_at: usize,
    path: &Path,
) -> Result<(Voxels, usize, Option<VoxelSize>), IoError> {
    let bad = |m: &str| IoError::format(path, m.to_string());
    let xml = String::from_utf8_lossy(&bytes[..appended_at]);
    let file = element(&xml, "VTKFile").ok_or_else(|| bad("no <VTKFile> element"))?;
    if attribute(file, "type") != Some("ImageData") {
        return Err(bad("not VTK ImageData (a .vti image needs <ImageData>)"));
    }
    if attribute(file, "compressor").is_some() {
        return Err(bad("compressed raw appended data are not supported"));
    }
    let endian = match attribute(file, "byte_order") {
        Some("BigEndian") => Endian::Big,
        _ => Endian::Little,
    };
    let header_bytes = match attribute(file, "header_type") {
        Some("UInt64") => 8,
        _ => 4,
    };
    let image = element(&xml, "ImageData").ok_or_else(|| bad("no <ImageData> element"))?;
    let numbers = |text: Option<&str>| -> Option<Vec<f64>> {
        text?.split_whitespace().map(|v| v.parse().ok()).collect()
    };
    let extent = numbers(attribute(image, "WholeExtent"))
        .filter(|e| e.len() == 6)
        .ok_or_else(|| bad("bad or missing WholeExtent"))?;
    let points: [usize; 3] =
        std::array::from_fn(|a| (extent[2 * a + 1] - extent[2 * a]) as usize + 1);
    // Cell data first, as in the vtkio path.
    let (section, shape, at) = if let Some(i) = xml.find("<CellData") {
        (&xml[i..], points.map(|p| (p - 1).max(1)), "cell")
    } else if let Some(i) = xml.find("<PointData") {
        (&xml[i..], points, "point")
    } else {
        return Err(bad("holds no cell or point data"));
    };
    let array = element(section, "DataArray").ok_or_else(|| bad("no <DataArray>"))?;
    let name = attribute(array, "Name").unwrap_or("");
    if attribute(array, "NumberOfComponents").is_some_and(|c| c != "1") {
        return Err(bad(&format!("array `{name}` has several components")));
    }
    let ty = attribute(array, "type").unwrap_or("");
    let dtype = match ty {
        "Int8" => SampleType::I8,
        "UInt8" => SampleType::U8,
        "Int16" => SampleType::I16,
        "UInt16" => SampleType::U16,
        "Int32" => SampleType::I32,
        "UInt32" => SampleType::U32,
        "Int64" => SampleType::I64,
        "UInt64" => SampleType::U64,
        "Float32" => SampleType::F32,
        "Float64" => SampleType::F64,
        _ => {
            return Err(bad(&format!(
                "array `{name}` has type `{ty}`: expected an integer or float type"
            )))
        }
    };
    let offset: usize = attribute(array, "offset")
        .and_then(|o| o.parse().ok())
        .ok_or_else(|| bad(&format!("array `{name}` has no offset")))?;
    let underscore = appended_at
        + find(&bytes[appended_at..], b"_")
            .ok_or_else(|| bad("no `_` starting the appended data"))?;
    let start = underscore + 1 + offset + header_bytes;
    let n: usize = shape.iter().product();
    let end = start + n * dtype.bytes();
    if end > bytes.len() {
        return Err(IoError::read(
            path,
            format!("array `{name}`: appended data are truncated"),
        ));
    }
    info!("{}: {at} data array `{name}`", path.display());
    let voxels = decode(&bytes[start..end], dtype, endian).into_x_fastest(shape, path)?;
    let dim = if shape[2] == 1 { 2 } else { 3 };
    let spacing = numbers(attribute(image, "Spacing"))
        .filter(|s| s.len() == 3)
        .map_or([1.0; 3], |s| [s[0], s[1], s[2]]);
    Ok((voxels, dim, unitless_spacing(spacing, dim, "VTI Spacing")))
}
