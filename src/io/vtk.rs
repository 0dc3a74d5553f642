//! ParaView output: particle clouds as VTK XML unstructured grids (`.vtu`) and time series
//! as ParaView collections (`.pvd`).
//!
//! A `.vtu` holds one `VTK_VERTEX` cell per particle so that ParaView shows the points
//! without a filter. Data arrays are base64 binary (little endian, UInt64 headers).
//! VTK points and vectors have 3 components: 2D positions get z = 0 and 2D vectors a zero
//! third component.

use super::{atomic_write, write_bytes_atomic, xml_escape, FieldRef, IoError};
use crate::scene::Scene;
use std::path::{Path, PathBuf};
use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, IOBuffer, UnstructuredGridPiece,
    Version, VertexNumbers, Vtk,
};

/// Pad a flattened `N×dim` array to `N×3` (zeros in the missing components).
fn to_3d(values: &[f64], dim: usize) -> Vec<f64> {
    if dim == 3 {
        return values.to_vec();
    }
    let mut out = Vec::with_capacity(values.len() / dim * 3);
    for chunk in values.chunks_exact(dim) {
        out.extend_from_slice(chunk);
        out.extend(std::iter::repeat_n(0.0, 3 - dim));
    }
    out
}

/// Write a point cloud to `path` as a `.vtu` (atomic). `positions` is flattened `N×dim`
/// (m); each field is a scalar (N f64), a vector (N×dim f64, written with 3 components) or
/// a u8 code (N) per point.
pub fn write_vtu(
    path: &Path,
    dim: usize,
    positions: &[f64],
    fields: &[(&str, FieldRef)],
) -> Result<(), IoError> {
    if !(2..=3).contains(&dim) {
        return Err(IoError::write(
            path,
            format!("dim = {dim}, expected 2 or 3"),
        ));
    }
    if !positions.len().is_multiple_of(dim) {
        return Err(IoError::write(
            path,
            format!(
                "{} position values are not a multiple of dim = {dim}",
                positions.len()
            ),
        ));
    }
    let n = positions.len() / dim;
    if u32::try_from(n).is_err() {
        return Err(IoError::write(
            path,
            format!("{n} points are more than a .vtu piece holds"),
        ));
    }
    let mut point_data = Vec::with_capacity(fields.len());
    for (name, field) in fields {
        field
            .check_len(n, dim)
            .map_err(|m| IoError::write(path, format!("field `{name}`: {m}")))?;
        let attribute = match field {
            FieldRef::Scalar(v) => Attribute::scalars(*name, 1).with_data(v.to_vec()),
            FieldRef::Vector(v) => Attribute::generic(*name, 3).with_data(to_3d(v, dim)),
            FieldRef::U8(v) => Attribute::scalars(*name, 1).with_data(v.to_vec()),
        };
        point_data.push(attribute);
    }
    let piece = UnstructuredGridPiece {
        points: IOBuffer::F64(to_3d(positions, dim)),
        cells: Cells {
            cell_verts: VertexNumbers::XML {
                connectivity: (0..n as u64).collect(),
                offsets: (1..=n as u64).collect(),
            },
            types: vec![CellType::Vertex; n],
        },
        data: Attributes {
            point: point_data,
            cell: Vec::new(),
        },
    };
    let vtk = Vtk {
        version: Version::new_xml(1, 0),
        byte_order: ByteOrder::LittleEndian,
        title: String::new(),
        file_path: None,
        data: DataSet::inline(piece),
    };
    let mut bytes = Vec::new();
    // vtkio leaves out the XML declaration; VTK's reader accepts both, tools expect it.
    bytes.extend_from_slice(b"<?xml version=\"1.0\"?>\n");
    vtk.write_xml(&mut bytes)
        .map_err(|e| IoError::write(path, format!("VTK encoding: {e}")))?;
    write_bytes_atomic(path, &bytes)
}

/// Write the particles of `scene` to `path` as a `.vtu` (atomic), with point data `kind`
/// (u8: 0 fluid, 1 solid), `normal` (3 components), `surface_distance` (m) and `volume`
/// (m^D).
pub fn write_scene_vtu<const D: usize>(path: &Path, scene: &Scene<D>) -> Result<(), IoError> {
    let p = &scene.particles;
    let flat = |v: &[crate::math::Vector<D>]| -> Vec<f64> {
        v.iter().flat_map(|x| x.iter().copied()).collect()
    };
    let kinds = p.kinds();
    let normals = flat(&p.normals);
    write_vtu(
        path,
        D,
        &flat(&p.positions),
        &[
            ("kind", FieldRef::U8(&kinds)),
            ("normal", FieldRef::Vector(&normals)),
            ("surface_distance", FieldRef::Scalar(&p.surface_distance)),
            ("volume", FieldRef::Scalar(&p.volumes)),
        ],
    )
}

/// Write a ParaView collection (`.pvd`) listing `(time (s), file name relative to the .pvd)`
/// entries, in the given order (atomic).
pub fn write_pvd(path: &Path, entries: &[(f64, String)]) -> Result<(), IoError> {
    let mut xml = String::from(
        "<?xml version=\"1.0\"?>\n\
         <VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (time, file) in entries {
        if !time.is_finite() {
            return Err(IoError::write(
                path,
                format!("entry `{file}` has time = {time}"),
            ));
        }
        xml.push_str(&format!(
            "    <DataSet timestep=\"{time:e}\" group=\"\" part=\"0\" file=\"{}\"/>\n",
            xml_escape(file)
        ));
    }
    xml.push_str("  </Collection>\n</VTKFile>\n");
    atomic_write(path, |tmp| {
        std::fs::write(tmp, xml.as_bytes()).map_err(|e| IoError::write(path, e))
    })
}

/// A `.pvd` time series of `.vtu` frames in `series/` under a directory: frames are added
/// one by one (the first error is kept and the frames after it are skipped), the collection
/// is written at the end.
pub struct VtuSeries {
    dir: PathBuf,
    entries: Vec<(f64, String)>,
    error: Option<IoError>,
}

impl VtuSeries {
    /// A series whose collection will be `dir/series.pvd`.
    pub fn new(dir: &Path) -> Self {
        Self {
            dir: dir.to_path_buf(),
            entries: Vec::new(),
            error: None,
        }
    }

    /// A series that goes on from the frames `entries` (time, path relative to `dir`) a
    /// run before it wrote, for a resumed run: its frames are numbered after them.
    pub fn continuing(dir: &Path, entries: Vec<(f64, String)>) -> Self {
        Self {
            dir: dir.to_path_buf(),
            entries,
            error: None,
        }
    }

    /// The path (relative to the series' directory) of frame `index`.
    pub fn frame_name(index: usize) -> String {
        format!("series/frame_{index:05}.vtu")
    }

    /// Write the frame at `time` (s) as `series/frame_NNNNN.vtu` ([`write_vtu`]).
    pub fn add(&mut self, time: f64, dim: usize, positions: &[f64], fields: &[(&str, FieldRef)]) {
        if self.error.is_some() {
            return;
        }
        let name = Self::frame_name(self.entries.len());
        let series = self.dir.join("series");
        let result = std::fs::create_dir_all(&series)
            .map_err(|e| IoError::write(&series, e))
            .and_then(|()| write_vtu(&self.dir.join(&name), dim, positions, fields));
        match result {
            Ok(()) => self.entries.push((time, name)),
            Err(e) => self.error = Some(e),
        }
    }

    /// Write the collection (or return the first frame's error); its path and the number
    /// of frames.
    pub fn finish(self) -> Result<(PathBuf, usize), IoError> {
        if let Some(e) = self.error {
            return Err(e);
        }
        let path = self.dir.join("series.pvd");
        write_pvd(&path, &self.entries)?;
        Ok((path, self.entries.len()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read_back(path: &Path) -> UnstructuredGridPiece {
        let vtk = Vtk::import(path).unwrap();
        match vtk.data {
            DataSet::UnstructuredGrid { pieces, .. } => pieces
                .into_iter()
                .next()
                .unwrap()
                .into_loaded_piece_data(None)
                .unwrap(),
            other => panic!("expected an unstructured grid, got {other:?}"),
        }
    }

    fn point_array<'a>(
        piece: &'a UnstructuredGridPiece,
        name: &str,
    ) -> &'a vtkio::model::DataArray {
        piece
            .data
            .point
            .iter()
            .find_map(|a| match a {
                Attribute::DataArray(d) if d.name == name => Some(d),
                _ => None,
            })
            .unwrap_or_else(|| panic!("no point array {name}"))
    }

    #[test]
    fn vtu_2d_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("pts.vtu");
        let positions = [0.0, 0.0, 1.0, 0.5, 2.0, 1.5];
        let pressure = [10.0, 20.0, 30.0];
        let velocity = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let phase = [0u8, 1, 1];
        write_vtu(
            &path,
            2,
            &positions,
            &[
                ("pressure", FieldRef::Scalar(&pressure)),
                ("velocity", FieldRef::Vector(&velocity)),
                ("phase", FieldRef::U8(&phase)),
            ],
        )
        .unwrap();
        assert!(!dir.path().join("pts.vtu.tmp").exists());
        let piece = read_back(&path);
        assert_eq!(piece.num_points(), 3);
        assert_eq!(piece.cells.types, vec![CellType::Vertex; 3]);
        let points: Vec<f64> = piece.points.cast_into().unwrap();
        assert_eq!(points, vec![0.0, 0.0, 0.0, 1.0, 0.5, 0.0, 2.0, 1.5, 0.0]);
        let p: Vec<f64> = point_array(&piece, "pressure").data.cast_into().unwrap();
        assert_eq!(p, pressure);
        let v = point_array(&piece, "velocity");
        assert_eq!(v.num_comp(), 3);
        let v: Vec<f64> = v.data.cast_into().unwrap();
        assert_eq!(v, vec![1.0, 2.0, 0.0, 3.0, 4.0, 0.0, 5.0, 6.0, 0.0]);
        let ph: Vec<u8> = point_array(&piece, "phase").data.cast_into().unwrap();
        assert_eq!(ph, phase);
        check_with_python_vtk(&path, 3);
    }

    #[test]
    fn scene_vtu_and_bad_input() {
        use crate::kernel::KernelKind;
        use crate::math::{Domain, Vector};
        use crate::particles::ParticleSet;
        let dir = tempfile::tempdir().unwrap();
        let particles = ParticleSet::<3>::from_parts(
            vec![Vector::<3>::new(0.1, 0.2, 0.3)],
            vec![Vector::<3>::new(1.0, 1.0, 1.0)],
            vec![Vector::<3>::new(0.0, 0.0, 1.0)],
            vec![0.4, -0.05],
            1e-3,
        );
        let scene = Scene {
            particles,
            domain: Domain::new(Vector::<3>::zeros(), Vector::<3>::repeat(1.0), [true; 3]),
            spacing: 0.1,
            smoothing_length: 0.1,
            kernel: KernelKind::WendlandC2,
            voxel_size: None,
            porosity: 0.5,
            flow_axis: 0,
            buffer_layers: 0,
            source: String::new(),
            units: Default::default(),
            report: Default::default(),
            grid: None,
        };
        let path = dir.path().join("scene.vtu");
        write_scene_vtu(&path, &scene).unwrap();
        let piece = read_back(&path);
        assert_eq!(piece.num_points(), 2);
        let kind: Vec<u8> = point_array(&piece, "kind").data.cast_into().unwrap();
        assert_eq!(kind, [0, 1]);
        let normal: Vec<f64> = point_array(&piece, "normal").data.cast_into().unwrap();
        assert_eq!(normal, [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        let d: Vec<f64> = point_array(&piece, "surface_distance")
            .data
            .cast_into()
            .unwrap();
        assert_eq!(d, [0.4, -0.05]);
        check_with_python_vtk(&path, 2);

        let bad = dir.path().join("bad.vtu");
        let msg = write_vtu(&bad, 3, &[0.0; 6], &[("p", FieldRef::Scalar(&[1.0]))])
            .unwrap_err()
            .to_string();
        assert!(msg.contains("bad.vtu") && msg.contains("`p`"), "{msg}");
        assert!(write_vtu(&bad, 3, &[0.0; 5], &[]).is_err());
        assert!(!bad.exists());
    }

    #[test]
    fn pvd_lists_entries() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("series.pvd");
        write_pvd(
            &path,
            &[(0.0, "s_0.vtu".into()), (1.5e-3, "a&b.vtu".into())],
        )
        .unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.contains("type=\"Collection\""));
        assert!(
            text.contains("timestep=\"1.5e-3\" group=\"\" part=\"0\" file=\"a&amp;b.vtu\""),
            "{text}"
        );
        assert_eq!(text.matches("<DataSet ").count(), 2);
        assert!(write_pvd(&path, &[(f64::NAN, "x.vtu".into())]).is_err());
    }

    /// Read `path` with Python's VTK, if installed, and check the point count.
    fn check_with_python_vtk(path: &Path, n: usize) {
        let has_vtk = std::process::Command::new("python3")
            .args(["-c", "import vtk"])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false);
        if !has_vtk {
            eprintln!("python3 vtk not available: skipping the VTK reader check");
            return;
        }
        let script = format!(
            "import vtk\nr = vtk.vtkXMLUnstructuredGridReader()\nr.SetFileName({:?})\nr.Update()\n\
             g = r.GetOutput()\nassert g.GetNumberOfPoints() == {n}, g.GetNumberOfPoints()\n\
             assert g.GetNumberOfCells() == {n}\n",
            path.display().to_string()
        );
        let out = std::process::Command::new("python3")
            .args(["-c", &script])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}
