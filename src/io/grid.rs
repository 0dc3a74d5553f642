//! Fields on a voxel grid (`porekit export --grid`): VTK ImageData (`.vti`), NumPy (`.npy`)
//! and 32-bit float TIFF stacks (`.tif`).
//!
//! Fields come in x fastest (a voxel's `D` vector components adjacent), `dims` voxels per
//! axis. Each format's axis rule:
//! - `.vti`: cell data, one value per voxel; the grid's points are the voxel corners, so
//!   `Origin` is the corner of voxel 0 and `Spacing` the voxel size (stored by the VTK
//!   writer in single precision). 2D grids have one layer of points in z.
//! - `.npy`: C order, shape `(nx, ny[, nz])` (vectors add a last axis of `D` components),
//!   so `a[x, y, z]` is voxel (x, y, z) as porespy indexes images.
//! - `.tif`: one page per z slice, rows y, columns x (the layout `porekit mesh` reads);
//!   real fields as 32-bit floats, u8 fields as 8-bit grey; a vector field gives one file
//!   per component.

use super::{write_bytes_atomic, FieldRef, IoError};
use std::path::Path;
use vtkio::model::{
    Attribute, Attributes, ByteOrder, DataSet, Extent, ImageDataPiece, Piece, RangeExtent, Version,
    Vtk,
};

/// Check every field against `dims` and `dim` components; the error names the field.
fn check_fields(path: &Path, dims: &[usize], fields: &[(&str, FieldRef)]) -> Result<(), IoError> {
    if !(2..=3).contains(&dims.len()) || dims.contains(&0) {
        return Err(IoError::write(
            path,
            format!("grid dims {dims:?}: 2 or 3 positive counts expected"),
        ));
    }
    let n: usize = dims.iter().product();
    for (name, field) in fields {
        field
            .check_len(n, dims.len())
            .map_err(|m| IoError::write(path, format!("field `{name}`: {m} (voxels)")))?;
    }
    Ok(())
}

/// Write `fields` as cell data of a VTK ImageData file (atomic). `origin` is the lower
/// corner of voxel 0 (m), `voxel_size` its edge (m).
pub fn write_vti(
    path: &Path,
    dims: &[usize],
    voxel_size: f64,
    origin: &[f64],
    fields: &[(&str, FieldRef)],
) -> Result<(), IoError> {
    check_fields(path, dims, fields)?;
    let dim = dims.len();
    let mut cell = Vec::with_capacity(fields.len());
    for (name, field) in fields {
        cell.push(match field {
            FieldRef::Scalar(v) => Attribute::scalars(*name, 1).with_data(v.to_vec()),
            FieldRef::Vector(v) => Attribute::generic(*name, 3).with_data(pad_to_3d(v, dim)),
            FieldRef::U8(v) => Attribute::scalars(*name, 1).with_data(v.to_vec()),
        });
    }
    let points = |a: usize| -> i32 { dims.get(a).map_or(0, |&n| n as i32) };
    let extent = Extent::Ranges(RangeExtent::from([
        0..=points(0),
        0..=points(1),
        0..=points(2),
    ]));
    let corner = |a: usize| origin.get(a).copied().unwrap_or(0.0) as f32;
    let vtk = Vtk {
        version: Version::new_xml(1, 0),
        byte_order: ByteOrder::LittleEndian,
        title: String::new(),
        file_path: None,
        data: DataSet::ImageData {
            extent: extent.clone(),
            origin: [corner(0), corner(1), corner(2)],
            spacing: [voxel_size as f32; 3],
            meta: None,
            pieces: vec![Piece::Inline(Box::new(ImageDataPiece {
                extent,
                data: Attributes {
                    point: Vec::new(),
                    cell,
                },
            }))],
        },
    };
    let mut bytes = b"<?xml version=\"1.0\"?>\n".to_vec();
    vtk.write_xml(&mut bytes)
        .map_err(|e| IoError::write(path, format!("VTK encoding: {e}")))?;
    write_bytes_atomic(path, &bytes)
}

/// Pad flattened `dim`-vectors to 3 components.
fn pad_to_3d(v: &[f64], dim: usize) -> Vec<f64> {
    v.chunks_exact(dim)
        .flat_map(|c| (0..3).map(move |a| c.get(a).copied().unwrap_or(0.0)))
        .collect()
}

/// Voxel index (x fastest) of each C-order position of an `[x, y, z]` array.
fn c_order(dims: &[usize]) -> impl Iterator<Item = usize> + '_ {
    let n: usize = dims.iter().product();
    (0..n).map(move |mut c| {
        // c = ((x * ny) + y) * nz + z: peel z first.
        let mut index = 0;
        let mut stride = 1;
        let mut coords = [0usize; 3];
        for a in (0..dims.len()).rev() {
            coords[a] = c % dims[a];
            c /= dims[a];
        }
        for a in 0..dims.len() {
            index += coords[a] * stride;
            stride *= dims[a];
        }
        index
    })
}

/// Write one field as a `.npy` file (format 1.0, little endian, C order, shape
/// `(nx, ny[, nz][, dim])`; atomic).
pub fn write_npy(path: &Path, dims: &[usize], name: &str, field: FieldRef) -> Result<(), IoError> {
    check_fields(path, dims, &[(name, field)])?;
    let dim = dims.len();
    let mut shape: Vec<usize> = dims.to_vec();
    let (descr, mut body) = match field {
        FieldRef::Scalar(v) => (
            "<f8",
            c_order(dims)
                .flat_map(|i| v[i].to_le_bytes())
                .collect::<Vec<u8>>(),
        ),
        FieldRef::Vector(v) => {
            shape.push(dim);
            (
                "<f8",
                c_order(dims)
                    .flat_map(|i| {
                        v[i * dim..(i + 1) * dim]
                            .iter()
                            .flat_map(|x| x.to_le_bytes())
                    })
                    .collect(),
            )
        }
        FieldRef::U8(v) => ("|u1", c_order(dims).map(|i| v[i]).collect()),
    };
    let shape_text = shape.iter().map(|n| format!("{n}, ")).collect::<String>();
    let mut header = format!(
        "{{'descr': '{descr}', 'fortran_order': False, 'shape': ({}), }}",
        shape_text.trim_end_matches(' ')
    );
    // Magic, version, header length, header padded with spaces and a newline to 64 bytes.
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat(unpadded.next_multiple_of(64) - unpadded));
    header.push('\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    bytes.append(&mut body);
    write_bytes_atomic(path, &bytes)
}

/// Write one scalar or u8 field as a TIFF stack: a page per z slice, rows y, columns x
/// (f64 stored as 32-bit float; atomic).
pub fn write_tiff(path: &Path, dims: &[usize], name: &str, field: FieldRef) -> Result<(), IoError> {
    use tiff::encoder::{colortype, TiffEncoder};
    check_fields(path, dims, &[(name, field)])?;
    let (nx, ny) = (dims[0], dims[1]);
    let (w, h) = match (u32::try_from(nx), u32::try_from(ny)) {
        (Ok(w), Ok(h)) => (w, h),
        _ => {
            return Err(IoError::write(
                path,
                format!("slices of {nx} x {ny} are too large for TIFF"),
            ))
        }
    };
    let page = nx * ny;
    let pages = dims.get(2).copied().unwrap_or(1);
    super::atomic_write(path, |tmp| {
        let file = std::fs::File::create(tmp).map_err(|e| IoError::write(path, e))?;
        let mut enc =
            TiffEncoder::new(std::io::BufWriter::new(file)).map_err(|e| IoError::write(path, e))?;
        for z in 0..pages {
            let range = z * page..(z + 1) * page;
            let written = match field {
                FieldRef::Scalar(v) => {
                    let slice: Vec<f32> = v[range].iter().map(|&x| x as f32).collect();
                    enc.write_image::<colortype::Gray32Float>(w, h, &slice)
                }
                FieldRef::U8(v) => enc.write_image::<colortype::Gray8>(w, h, &v[range]),
                FieldRef::Vector(_) => {
                    return Err(IoError::write(
                        path,
                        format!("field `{name}` is a vector: write one component per file"),
                    ))
                }
            };
            written.map_err(|e| IoError::write(path, format!("page {z}: {e}")))?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_is_indexed_x_y_z() {
        let dir = tempfile::tempdir().unwrap();
        let dims = [3, 2, 2];
        // value = x + 10 y + 100 z, stored x fastest.
        let v: Vec<f64> = (0..12)
            .map(|i| (i % 3 + 10 * (i / 3 % 2) + 100 * (i / 6)) as f64)
            .collect();
        let path = dir.path().join("a.npy");
        write_npy(&path, &dims, "a", FieldRef::Scalar(&v)).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
        let header_len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + header_len) % 64, 0);
        let header = std::str::from_utf8(&bytes[10..10 + header_len]).unwrap();
        assert!(
            header.contains("'shape': (3, 2, 2, )") || header.contains("'shape': (3, 2, 2,)"),
            "{header}"
        );
        let data: Vec<f64> = bytes[10 + header_len..]
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect();
        // C order: z fastest, then y, then x.
        let expected: Vec<f64> = (0..3)
            .flat_map(|x| {
                (0..2).flat_map(move |y| (0..2).map(move |z| (x + 10 * y + 100 * z) as f64))
            })
            .collect();
        assert_eq!(data, expected);

        let bad = dir.path().join("bad.npy");
        let msg = write_npy(&bad, &dims, "short", FieldRef::Scalar(&v[..5]))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("bad.npy") && msg.contains("`short`"), "{msg}");
        assert!(!bad.exists());
    }

    #[test]
    fn vti_has_cell_data_on_the_voxel_corners() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("g.vti");
        let dims = [3, 2, 2];
        let p: Vec<f64> = (0..12).map(f64::from).collect();
        let u: Vec<f64> = (0..36).map(f64::from).collect();
        let solid = [0u8, 1, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0];
        write_vti(
            &path,
            &dims,
            5e-6,
            &[1e-5, 0.0, 2.5e-6],
            &[
                ("pressure", FieldRef::Scalar(&p)),
                ("velocity", FieldRef::Vector(&u)),
                ("solid", FieldRef::U8(&solid)),
            ],
        )
        .unwrap();
        let vtk = Vtk::import(&path).unwrap();
        let DataSet::ImageData {
            extent,
            origin,
            spacing,
            pieces,
            ..
        } = vtk.data
        else {
            panic!("not image data");
        };
        assert_eq!(
            extent,
            Extent::Ranges(RangeExtent::from([0..=3, 0..=2, 0..=2]))
        );
        assert_eq!(origin, [1e-5, 0.0, 2.5e-6]);
        assert_eq!(spacing, [5e-6; 3]);
        let piece = pieces[0].load_piece_data(None).unwrap();
        let array = |name: &str| match piece.data.cell.iter().find(|a| a.name() == name) {
            Some(Attribute::DataArray(d)) => d.clone(),
            _ => panic!("no cell array {name}"),
        };
        assert_eq!(array("pressure").data.cast_into::<f64>().unwrap(), p);
        assert_eq!(array("velocity").num_comp(), 3);
        assert_eq!(array("velocity").data.cast_into::<f64>().unwrap(), u);
        assert_eq!(array("solid").data.cast_into::<u8>().unwrap(), solid);
        // The decimal the voxel size was given in, not a float32 expansion of it.
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            text.contains("Spacing=\"0.000005 0.000005 0.000005\""),
            "{text}"
        );

        // 2D: one layer of points in z, the vectors padded to 3 components.
        let flat = dir.path().join("flat.vti");
        write_vti(
            &flat,
            &[3, 2],
            1.0,
            &[0.0, 0.0],
            &[("velocity", FieldRef::Vector(&u[..12]))],
        )
        .unwrap();
        let text = std::fs::read_to_string(&flat).unwrap();
        assert!(text.contains("WholeExtent=\"0 3 0 2 0 0\""), "{text}");
        assert!(text.contains("NumberOfComponents=\"3\""), "{text}");
        let msg = write_vti(
            &flat,
            &[3, 2],
            1.0,
            &[0.0, 0.0],
            &[("p", FieldRef::Scalar(&p))],
        )
        .unwrap_err()
        .to_string();
        assert!(msg.contains("flat.vti") && msg.contains("`p`"), "{msg}");
    }

    #[test]
    fn tiff_pages_are_z_slices() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.tif");
        let v: Vec<f64> = (0..12).map(f64::from).collect();
        write_tiff(&path, &[3, 2, 2], "s", FieldRef::Scalar(&v)).unwrap();
        let mut dec = tiff::decoder::Decoder::new(std::fs::File::open(&path).unwrap()).unwrap();
        assert_eq!(dec.dimensions().unwrap(), (3, 2));
        dec.next_image().unwrap();
        match dec.read_image().unwrap() {
            tiff::decoder::DecodingResult::F32(page) => {
                assert_eq!(page, [6.0, 7.0, 8.0, 9.0, 10.0, 11.0])
            }
            _ => panic!("expected 32-bit float pages"),
        }
        assert!(write_tiff(&path, &[3, 2, 2], "u", FieldRef::Vector(&[0.0; 36])).is_err());
    }
}
