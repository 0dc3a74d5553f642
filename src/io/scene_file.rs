//! The HDF5 scene file (DESIGN.md "Scene file"), and the same layout with extra fields for
//! state and checkpoint files.
//!
//! Root attributes: `format = "porekit-scene"`, `version` (u32), `dim` (u32), `spacing` (m),
//! `smoothing_length` (m), `kernel` (string), `domain_min`, `domain_max` (f64 × dim, m),
//! `periodic` (u8 × dim), `voxel_size` (m, NaN when the scene is not from an image),
//! `porosity`, `flow_axis` (u32), `buffer_layers` (u32), `source` (TOML text),
//! `length_unit` (`m`, or `reduced`: every length and unit label in the scene's own unit;
//! absent in older files, which are in metres),
//! `porekit_version`, every field of [`MeshReport`] under its own name (f64 or u64), and the
//! counts `particles_fluid`, `particles_solid` (u64).
//!
//! Datasets under `/particles`: `position` (N×dim f64, m), `kind` (N u8: 0 fluid, 1 solid,
//! fluid first), `normal` (N×dim f64), `surface_distance` (N f64, m), `volume` (N f64, m^dim).
//! State files add their own datasets there and their own root attributes
//! ([`write_scene_with_fields`]); [`read_scene`] ignores them.

use super::{atomic_write, AttrValue, FieldData, FieldRef, IoError, StateExtras};
use crate::kernel::KernelKind;
use crate::math::{Domain, Vector};
use crate::particles::{ParticleSet, KIND_FLUID, KIND_SOLID};
use crate::scene::{MeshReport, Scene, VoxelGrid, SCENE_VERSION};
use crate::units::{Units, LENGTH_UNIT_KEY};
use hdf5::types::{FloatSize, IntSize, TypeDescriptor, VarLenUnicode};
use std::path::Path;

/// Value of the root attribute `format` of every scene (and state) file.
pub const SCENE_FORMAT: &str = "porekit-scene";

/// Root attributes written by [`write_scene`]; extra attributes may not reuse these names.
const CORE_ATTRS: &[&str] = &[
    "format",
    "version",
    "dim",
    "spacing",
    "smoothing_length",
    "kernel",
    "domain_min",
    "domain_max",
    "periodic",
    "voxel_size",
    "porosity",
    "flow_axis",
    "buffer_layers",
    "source",
    "porekit_version",
    "particles_fluid",
    "particles_solid",
    "relaxation_iterations",
    "relaxation_residual",
    "wall_number_density_spread",
    "first_layer_max_offset",
    "first_layer_mean_offset",
    "solid_dropped",
    "fluid_removed_unconnected",
    "volume_removed_unconnected",
    "connected_porosity",
    "grid_dims",
    "grid_voxel_size",
    "grid_origin",
    "grid_image_origin",
    "length_unit",
];

/// Datasets under `/particles` written by [`write_scene`].
const CORE_FIELDS: &[&str] = &["position", "kind", "normal", "surface_distance", "volume"];

/// `units` and `description` attributes of every per-particle dataset porekit writes; `{d}`
/// stands for the dimension. A field without an entry here is refused by the writer.
#[rustfmt::skip]
const DATASET_DOCS: &[(&str, &str, &str)] = &[
    ("position", "m", "particle centre (N x dim)"),
    ("kind", "1", "particle kind (see the legend attribute)"),
    ("normal", "1", "outward unit normal of the solid surface at solid particles, zero at fluid ones (N x dim)"),
    ("surface_distance", "m", "signed distance to the grain surface, negative inside solid"),
    ("volume", "m^{d}", "particle volume"),
    ("velocity", "m/s", "particle velocity (N x dim)"),
    ("number_density", "m^-{d}", "particle number density (mass density = particle mass x number density)"),
    ("pressure", "Pa", "pressure from the equation of state (steady solver: the Stokes pressure, zero mean)"),
    ("phase", "1", "fluid phase (see the legend attribute)"),
];

/// Legend of `/particles/kind`.
pub const KIND_LEGEND: &str = "0 fluid, 1 solid";

/// `units` and `description` of the per-particle dataset `name` in a `dim`-D file of a
/// scene in `system` units.
pub fn dataset_doc(name: &str, dim: usize, system: Units) -> Option<(String, &'static str)> {
    DATASET_DOCS
        .iter()
        .find(|(n, _, _)| *n == name)
        .map(|(_, units, description)| {
            let label = system.label(units);
            (label.replace("{d}", &dim.to_string()), *description)
        })
}

/// Write `scene` to `path` (atomic: `<path>.tmp`, then rename; the temporary file is removed
/// on error).
pub fn write_scene<const D: usize>(path: &Path, scene: &Scene<D>) -> Result<(), IoError> {
    write_scene_with_fields(path, scene, &StateExtras::default())
}

/// Write `scene` plus extra root attributes, a `/parameters` group and extra per-particle
/// datasets `/particles/<name>` (scalar: N f64, vector: N×D f64, u8: N), each with its
/// `units` and `description` ([`dataset_doc`]) and any `legend` given. Names may not clash
/// with the scene's own attributes and datasets. Atomic like [`write_scene`].
pub fn write_scene_with_fields<const D: usize>(
    path: &Path,
    scene: &Scene<D>,
    extras: &StateExtras,
) -> Result<(), IoError> {
    check_scene(scene).map_err(|m| IoError::write(path, m))?;
    let n = scene.particles.len();
    let StateExtras {
        attrs,
        parameters,
        fields,
        legends,
    } = *extras;
    for (name, _) in attrs {
        if name.is_empty() || CORE_ATTRS.contains(name) {
            return Err(IoError::write(
                path,
                format!("extra attribute name `{name}` is reserved or empty"),
            ));
        }
    }
    for (name, field) in fields {
        if name.is_empty() || name.contains('/') || CORE_FIELDS.contains(name) {
            return Err(IoError::write(
                path,
                format!("extra field name `{name}` is reserved, empty or contains `/`"),
            ));
        }
        field
            .check_len(n, D)
            .map_err(|m| IoError::write(path, format!("field `{name}`: {m}")))?;
        if dataset_doc(name, D, scene.units).is_none() {
            return Err(IoError::write(
                path,
                format!(
                    "field `{name}` has no units and description (io::scene_file::DATASET_DOCS)"
                ),
            ));
        }
    }
    for (name, _) in legends {
        if !(CORE_FIELDS.contains(name) || fields.iter().any(|(f, _)| f == name)) {
            return Err(IoError::write(
                path,
                format!("legend for `{name}`, which is not a dataset of the file"),
            ));
        }
    }
    atomic_write(path, |tmp| {
        let file = hdf5::File::create(tmp).map_err(|e| IoError::write(path, e))?;
        write_contents(&file, scene, attrs, fields).map_err(|e| IoError::write(path, e))?;
        describe_datasets(&file, D, scene.units, legends).map_err(|e| IoError::write(path, e))?;
        if !parameters.is_empty() {
            let group = file
                .create_group("parameters")
                .map_err(|e| IoError::write(path, format!("group `parameters`: {e}")))?;
            put_attrs(&group, parameters).map_err(|e| IoError::write(path, e))?;
        }
        file.close().map_err(|e| IoError::write(path, e))
    })
}

/// `units`, `description` and `legend` attributes on every dataset under `/particles`.
fn describe_datasets(
    file: &hdf5::File,
    dim: usize,
    system: Units,
    legends: &[(&str, &str)],
) -> Result<(), String> {
    let group = file
        .group("particles")
        .map_err(|e| format!("group `particles`: {e}"))?;
    for name in group.member_names().map_err(|e| e.to_string())? {
        let ds = group
            .dataset(&name)
            .map_err(|e| format!("dataset `particles/{name}`: {e}"))?;
        let (units, description) = dataset_doc(&name, dim, system)
            .ok_or_else(|| format!("dataset `particles/{name}` has no units and description"))?;
        put_str(&ds, "units", &units)?;
        put_str(&ds, "description", description)?;
        let legend = match legends.iter().find(|(n, _)| *n == name) {
            Some((_, legend)) => Some(*legend),
            None => (name == "kind").then_some(KIND_LEGEND),
        };
        if let Some(legend) = legend {
            put_str(&ds, "legend", legend)?;
        }
    }
    Ok(())
}

/// Attributes of any value type on `loc`.
pub(super) fn put_attrs(loc: &hdf5::Location, attrs: &[(&str, AttrValue)]) -> Result<(), String> {
    for (name, value) in attrs {
        match value {
            AttrValue::F64(v) => put_scalar(loc, name, *v)?,
            AttrValue::U64(v) => put_scalar(loc, name, *v)?,
            AttrValue::Str(s) => put_str(loc, name, s)?,
        }
    }
    Ok(())
}

/// Consistency of the particle arrays, as a message.
fn check_scene<const D: usize>(scene: &Scene<D>) -> Result<(), String> {
    let p = &scene.particles;
    let n = p.len();
    if p.normals.len() != n || p.surface_distance.len() != n || p.volumes.len() != n {
        return Err(format!(
            "scene is inconsistent: {n} positions, {} normals, {} surface distances, {} volumes",
            p.normals.len(),
            p.surface_distance.len(),
            p.volumes.len()
        ));
    }
    if p.n_fluid > n {
        return Err(format!(
            "scene is inconsistent: n_fluid = {} > {n} particles",
            p.n_fluid
        ));
    }
    Ok(())
}

fn write_contents<const D: usize>(
    file: &hdf5::File,
    scene: &Scene<D>,
    attrs: &[(&str, AttrValue)],
    fields: &[(&str, FieldRef)],
) -> Result<(), String> {
    put_str(file, "format", SCENE_FORMAT)?;
    put_scalar(file, "version", SCENE_VERSION)?;
    put_scalar(file, "dim", D as u32)?;
    put_scalar(file, "spacing", scene.spacing)?;
    put_scalar(file, "smoothing_length", scene.smoothing_length)?;
    put_str(file, "kernel", scene.kernel.name())?;
    put_slice(file, "domain_min", scene.domain.min.as_slice())?;
    put_slice(file, "domain_max", scene.domain.max.as_slice())?;
    let periodic: Vec<u8> = scene.domain.periodic.iter().map(|&p| p as u8).collect();
    put_slice(file, "periodic", &periodic)?;
    put_scalar(file, "voxel_size", scene.voxel_size.unwrap_or(f64::NAN))?;
    put_scalar(file, "porosity", scene.porosity)?;
    put_scalar(file, "flow_axis", to_u32("flow_axis", scene.flow_axis)?)?;
    put_scalar(
        file,
        "buffer_layers",
        to_u32("buffer_layers", scene.buffer_layers)?,
    )?;
    put_str(file, "source", &scene.source)?;
    put_str(file, LENGTH_UNIT_KEY, scene.units.name())?;
    put_str(file, "porekit_version", env!("CARGO_PKG_VERSION"))?;
    // Destructured without `..` so that a new report field fails to compile here.
    let MeshReport {
        relaxation_iterations,
        relaxation_residual,
        wall_number_density_spread,
        first_layer_max_offset,
        first_layer_mean_offset,
        solid_dropped,
        fluid_removed_unconnected,
        volume_removed_unconnected,
        connected_porosity,
    } = &scene.report;
    put_scalar(file, "relaxation_iterations", *relaxation_iterations as u64)?;
    put_scalar(file, "relaxation_residual", *relaxation_residual)?;
    put_scalar(
        file,
        "wall_number_density_spread",
        *wall_number_density_spread,
    )?;
    put_scalar(file, "first_layer_max_offset", *first_layer_max_offset)?;
    put_scalar(file, "first_layer_mean_offset", *first_layer_mean_offset)?;
    put_scalar(file, "solid_dropped", *solid_dropped as u64)?;
    put_scalar(
        file,
        "fluid_removed_unconnected",
        *fluid_removed_unconnected as u64,
    )?;
    put_scalar(
        file,
        "volume_removed_unconnected",
        *volume_removed_unconnected,
    )?;
    put_scalar(file, "connected_porosity", *connected_porosity)?;
    let p = &scene.particles;
    put_scalar(file, "particles_fluid", p.n_fluid as u64)?;
    put_scalar(file, "particles_solid", p.n_solid() as u64)?;
    let grid = scene.voxel_grid();
    let dims: Vec<u64> = grid.dims.iter().map(|&n| n as u64).collect();
    put_slice(file, "grid_dims", &dims)?;
    put_scalar(file, "grid_voxel_size", grid.voxel_size)?;
    put_slice(file, "grid_origin", grid.origin.as_slice())?;
    put_slice(file, "grid_image_origin", grid.image_origin.as_slice())?;
    put_attrs(file, attrs)?;

    let group = file
        .create_group("particles")
        .map_err(|err| format!("group `particles`: {err}"))?;
    let n = p.len();
    let flat = |v: &[Vector<D>]| -> Vec<f64> { v.iter().flat_map(|x| x.iter().copied()).collect() };
    put_dataset(&group, "position", &flat(&p.positions), &[n, D])?;
    put_dataset(&group, "kind", &p.kinds(), &[n])?;
    put_dataset(&group, "normal", &flat(&p.normals), &[n, D])?;
    put_dataset(&group, "surface_distance", &p.surface_distance, &[n])?;
    put_dataset(&group, "volume", &p.volumes, &[n])?;
    for (name, field) in fields {
        match field {
            FieldRef::Scalar(v) => put_dataset(&group, name, v, &[n])?,
            FieldRef::Vector(v) => put_dataset(&group, name, v, &[n, D])?,
            FieldRef::U8(v) => put_dataset(&group, name, v, &[n])?,
        }
    }
    Ok(())
}

fn to_u32(name: &str, v: usize) -> Result<u32, String> {
    u32::try_from(v).map_err(|_| format!("attribute `{name}` = {v} does not fit in u32"))
}

fn put_scalar<T: hdf5::H5Type>(loc: &hdf5::Location, name: &str, value: T) -> Result<(), String> {
    loc.new_attr::<T>()
        .shape(())
        .create(name)
        .and_then(|a| a.write_scalar(&value))
        .map_err(|err| format!("attribute `{name}`: {err}"))
}

fn put_slice<T: hdf5::H5Type>(
    loc: &hdf5::Location,
    name: &str,
    values: &[T],
) -> Result<(), String> {
    loc.new_attr::<T>()
        .shape(values.len())
        .create(name)
        .and_then(|a| a.write_raw(values))
        .map_err(|err| format!("attribute `{name}`: {err}"))
}

fn put_str(loc: &hdf5::Location, name: &str, value: &str) -> Result<(), String> {
    let v: VarLenUnicode = value
        .parse()
        .map_err(|err| format!("attribute `{name}`: cannot store string ({err})"))?;
    put_scalar(loc, name, v)
}

fn put_dataset<T: hdf5::H5Type>(
    group: &hdf5::Group,
    name: &str,
    values: &[T],
    shape: &[usize],
) -> Result<(), String> {
    let ds = group
        .new_dataset::<T>()
        .shape(shape)
        .create(name)
        .map_err(|err| format!("dataset `particles/{name}`: {err}"))?;
    if !values.is_empty() {
        ds.write_raw(values)
            .map_err(|err| format!("dataset `particles/{name}`: {err}"))?;
    }
    Ok(())
}

/// A dataset's data may be compressed up to this many times (deflate reaches about 1000x on
/// a constant array) before a declared size past [`STORAGE_CHECK_FLOOR`] is refused.
const MAX_COMPRESSION_RATIO: u128 = 4096;
/// Declared sizes up to this many bytes are read whatever the file stores.
const STORAGE_CHECK_FLOOR: u128 = 64 << 20;

/// Refuse to read dataset `name` of `path` when its declared size cannot be data the file
/// holds, before the read allocates it: an element count past the address space, or (with
/// `max_ratio`) more than `max_ratio` times the bytes the file stores for it (a dataset of
/// 10^12 particles in a file of a few kilobytes, whose chunks were never written).
pub(crate) fn check_storage(
    ds: &hdf5::Dataset,
    path: &Path,
    name: &str,
    max_ratio: Option<u128>,
) -> Result<(), IoError> {
    let shape = ds.shape();
    let elem = ds.dtype().map_or(1, |t| t.size()) as u128;
    let bytes = shape
        .iter()
        .try_fold(elem, |acc, &n| acc.checked_mul(n as u128))
        .filter(|&b| b <= isize::MAX as u128);
    let Some(bytes) = bytes else {
        return Err(IoError::format(
            path,
            format!("dataset `{name}` has shape {shape:?}: more data than fit in memory"),
        ));
    };
    if let Some(ratio) = max_ratio {
        let stored = ds.storage_size() as u128;
        if bytes > STORAGE_CHECK_FLOOR && bytes > ratio * stored {
            return Err(IoError::format(
                path,
                format!(
                    "dataset `{name}` has shape {shape:?} ({bytes} bytes), but the file stores \
                     only {stored} bytes of it: a dataset never written (or stored elsewhere) \
                     is not read"
                ),
            ));
        }
    }
    Ok(())
}

/// Open an HDF5 file for reading, with an error naming it.
fn open(path: &Path) -> Result<hdf5::File, IoError> {
    if !path.is_file() {
        return Err(IoError::read(path, "no such file"));
    }
    hdf5::File::open(path).map_err(|e| IoError::read(path, format!("not an HDF5 file ({e})")))
}

/// Reader of root attributes and particle datasets of one open file, for error messages.
struct Reader<'a> {
    path: &'a Path,
    file: hdf5::File,
}

impl Reader<'_> {
    fn attr(&self, name: &str) -> Result<hdf5::Attribute, IoError> {
        self.file
            .attr(name)
            .map_err(|_| IoError::format(self.path, format!("missing attribute `{name}`")))
    }

    fn scalar<T: hdf5::H5Type>(&self, name: &str) -> Result<T, IoError> {
        let a = self.attr(name)?;
        if !a.shape().is_empty() && a.size() != 1 {
            return Err(IoError::format(
                self.path,
                format!(
                    "attribute `{name}` has shape {:?}, expected a scalar",
                    a.shape()
                ),
            ));
        }
        a.read_raw::<T>()
            .ok()
            .and_then(|v| v.into_iter().next())
            .ok_or_else(|| self.type_error(name, &a, std::any::type_name::<T>()))
    }

    fn vec<T: hdf5::H5Type>(&self, name: &str, len: usize) -> Result<Vec<T>, IoError> {
        let a = self.attr(name)?;
        let shape = a.shape();
        let count = shape.iter().try_fold(1usize, |acc, &n| acc.checked_mul(n));
        if count != Some(len) {
            return Err(IoError::format(
                self.path,
                format!("attribute `{name}` has shape {shape:?}, expected {len} values"),
            ));
        }
        let v = a
            .read_raw::<T>()
            .map_err(|_| self.type_error(name, &a, std::any::type_name::<T>()))?;
        if v.len() != len {
            return Err(IoError::format(
                self.path,
                format!("attribute `{name}` has {} values, expected {len}", v.len()),
            ));
        }
        Ok(v)
    }

    fn string(&self, name: &str) -> Result<String, IoError> {
        let a = self.attr(name)?;
        read_string_attr(&a).ok_or_else(|| self.type_error(name, &a, "string"))
    }

    fn type_error(&self, name: &str, a: &hdf5::Attribute, expected: &str) -> IoError {
        let found = a
            .dtype()
            .and_then(|t| t.to_descriptor())
            .map(|d| d.to_string())
            .unwrap_or_else(|_| "unknown".into());
        IoError::format(
            self.path,
            format!("attribute `{name}` has type {found}, expected {expected}"),
        )
    }

    fn dataset<T: hdf5::H5Type>(&self, name: &str, shape: &[usize]) -> Result<Vec<T>, IoError> {
        let full = format!("particles/{name}");
        let ds = self
            .file
            .dataset(&full)
            .map_err(|_| IoError::format(self.path, format!("missing dataset `/{full}`")))?;
        if ds.shape() != shape {
            return Err(IoError::format(
                self.path,
                format!(
                    "dataset `/{full}` has shape {:?}, expected {shape:?}",
                    ds.shape()
                ),
            ));
        }
        check_storage(
            &ds,
            self.path,
            &format!("/{full}"),
            Some(MAX_COMPRESSION_RATIO),
        )?;
        if ds.size() == 0 {
            return Ok(Vec::new());
        }
        ds.read_raw::<T>()
            .map_err(|e| IoError::format(self.path, format!("dataset `/{full}`: {e}")))
    }
}

/// A string attribute, whatever HDF5 string type it was written with.
fn read_string_attr(a: &hdf5::Attribute) -> Option<String> {
    use hdf5::types::{FixedAscii, FixedUnicode, VarLenAscii};
    let desc = a.dtype().ok()?.to_descriptor().ok()?;
    match desc {
        TypeDescriptor::VarLenUnicode => {
            a.read_scalar::<VarLenUnicode>().ok().map(|s| s.to_string())
        }
        TypeDescriptor::VarLenAscii => a.read_scalar::<VarLenAscii>().ok().map(|s| s.to_string()),
        TypeDescriptor::FixedAscii(_) => a
            .read_scalar::<FixedAscii<1024>>()
            .ok()
            .map(|s| s.to_string()),
        TypeDescriptor::FixedUnicode(_) => a
            .read_scalar::<FixedUnicode<1024>>()
            .ok()
            .map(|s| s.to_string()),
        _ => None,
    }
}

/// Open `path` and check `format` and `version`; returns the reader and `dim`.
fn open_scene(path: &Path) -> Result<(Reader<'_>, usize), IoError> {
    let r = Reader {
        path,
        file: open(path)?,
    };
    let format = r
        .file
        .attr("format")
        .ok()
        .and_then(|a| read_string_attr(&a));
    match format {
        Some(f) if f == SCENE_FORMAT => {}
        Some(f) => {
            return Err(IoError::format(
                path,
                format!("not a porekit scene file: format = \"{f}\", expected \"{SCENE_FORMAT}\""),
            ))
        }
        None => {
            return Err(IoError::format(
                path,
                format!(
                    "not a porekit scene file: no string attribute `format` = \"{SCENE_FORMAT}\""
                ),
            ))
        }
    }
    let version: u32 = r.scalar("version")?;
    if version == 0 || version > SCENE_VERSION {
        return Err(IoError::format(
            path,
            format!(
                "scene file version = {version} is not supported: this build of porekit {} reads \
                 versions 1 to {SCENE_VERSION}",
                env!("CARGO_PKG_VERSION")
            ),
        ));
    }
    let dim: u32 = r.scalar("dim")?;
    if dim != 2 && dim != 3 {
        return Err(IoError::format(
            path,
            format!("attribute `dim` = {dim}, expected 2 or 3"),
        ));
    }
    Ok((r, dim as usize))
}

/// The dimension (2 or 3) of the scene in `path`, after checking `format == "porekit-scene"`
/// and `version <= SCENE_VERSION`.
pub fn read_scene_dim(path: &Path) -> Result<usize, IoError> {
    super::crash_guard::reading(path, || read_scene_dim_unguarded(path))
}

fn read_scene_dim_unguarded(path: &Path) -> Result<usize, IoError> {
    open_scene(path).map(|(_, dim)| dim)
}

/// Read the scene in `path` (also a state file: extra attributes and fields are ignored).
/// `D` must be the file's `dim` (see [`read_scene_dim`]).
pub fn read_scene<const D: usize>(path: &Path) -> Result<Scene<D>, IoError> {
    super::crash_guard::reading(path, || read_scene_unguarded::<D>(path))
}

fn read_scene_unguarded<const D: usize>(path: &Path) -> Result<Scene<D>, IoError> {
    let (r, dim) = open_scene(path)?;
    let bad = |m: String| IoError::format(path, m);
    if dim != D {
        return Err(bad(format!(
            "attribute `dim` = {dim}, but a {D}D scene was expected"
        )));
    }
    let kernel_name = r.string("kernel")?;
    let kernel = KernelKind::parse(&kernel_name).ok_or_else(|| {
        bad(format!(
            "attribute `kernel` = \"{kernel_name}\" is not a known kernel"
        ))
    })?;
    let min = r.vec::<f64>("domain_min", D)?;
    let max = r.vec::<f64>("domain_max", D)?;
    let periodic_raw = r.vec::<u8>("periodic", D)?;
    let mut periodic = [false; D];
    for (a, &p) in periodic_raw.iter().enumerate() {
        periodic[a] = match p {
            0 => false,
            1 => true,
            v => {
                return Err(bad(format!(
                    "attribute `periodic` has value {v} on axis {a}, expected 0 or 1"
                )))
            }
        };
    }
    let voxel_size: f64 = r.scalar("voxel_size")?;
    let flow_axis = r.scalar::<u32>("flow_axis")? as usize;
    if flow_axis >= D {
        return Err(bad(format!(
            "attribute `flow_axis` = {flow_axis}, but the scene is {D}D"
        )));
    }
    let report = MeshReport {
        relaxation_iterations: r.scalar::<u64>("relaxation_iterations")? as usize,
        relaxation_residual: r.scalar("relaxation_residual")?,
        wall_number_density_spread: r.scalar("wall_number_density_spread")?,
        first_layer_max_offset: r.scalar("first_layer_max_offset")?,
        first_layer_mean_offset: r.scalar("first_layer_mean_offset")?,
        solid_dropped: r.scalar::<u64>("solid_dropped")? as usize,
        fluid_removed_unconnected: r.scalar::<u64>("fluid_removed_unconnected")? as usize,
        volume_removed_unconnected: r.scalar("volume_removed_unconnected")?,
        connected_porosity: r.scalar("connected_porosity")?,
    };

    // Particle count from `/particles/kind`, then every dataset must match it.
    let n = r
        .file
        .dataset("particles/kind")
        .map_err(|_| bad("missing dataset `/particles/kind`".into()))?
        .shape()
        .first()
        .copied()
        .unwrap_or(0);
    let kinds: Vec<u8> = r.dataset("kind", &[n])?;
    let n_fluid = kinds.iter().take_while(|&&k| k == KIND_FLUID).count();
    if let Some(i) = kinds[n_fluid..].iter().position(|&k| k != KIND_SOLID) {
        let i = n_fluid + i;
        return Err(bad(format!(
            "dataset `/particles/kind` has value {} at particle {i}: kinds must be 0 (fluid) for \
             all fluid particles first, then 1 (solid)",
            kinds[i]
        )));
    }
    let n_fluid_attr = r.scalar::<u64>("particles_fluid")?;
    let n_solid_attr = r.scalar::<u64>("particles_solid")?;
    if n_fluid_attr != n_fluid as u64 || n_solid_attr != (n - n_fluid) as u64 {
        return Err(bad(format!(
            "attributes `particles_fluid` = {n_fluid_attr}, `particles_solid` = {n_solid_attr} \
             disagree with `/particles/kind` ({n_fluid} fluid, {} solid)",
            n - n_fluid
        )));
    }
    let to_vectors = |flat: Vec<f64>| -> Vec<Vector<D>> {
        flat.chunks_exact(D)
            .map(Vector::<D>::from_column_slice)
            .collect()
    };
    let positions = to_vectors(r.dataset("position", &[n, D])?);
    let normals = to_vectors(r.dataset("normal", &[n, D])?);
    let surface_distance = r.dataset("surface_distance", &[n])?;
    let volumes = r.dataset("volume", &[n])?;

    // Files written before the unit was stored are in metres.
    let unit_name = match r.file.attr(LENGTH_UNIT_KEY) {
        Ok(_) => Some(r.string(LENGTH_UNIT_KEY)?),
        Err(_) => None,
    };
    let units = Units::from_attribute(unit_name.as_deref()).map_err(bad)?;
    // Files written before the grid was stored have none: the scene box is used instead.
    let grid = if r.file.attr("grid_dims").is_ok() {
        let dims = r.vec::<u64>("grid_dims", D)?;
        Some(VoxelGrid {
            dims: std::array::from_fn(|a| dims[a] as usize),
            voxel_size: r.scalar("grid_voxel_size")?,
            origin: Vector::<D>::from_column_slice(&r.vec::<f64>("grid_origin", D)?),
            image_origin: Vector::<D>::from_column_slice(&r.vec::<f64>("grid_image_origin", D)?),
        })
    } else {
        None
    };
    let scene = Scene {
        particles: ParticleSet {
            positions,
            n_fluid,
            normals,
            surface_distance,
            volumes,
        },
        domain: Domain::new(
            Vector::<D>::from_column_slice(&min),
            Vector::<D>::from_column_slice(&max),
            periodic,
        ),
        spacing: r.scalar("spacing")?,
        smoothing_length: r.scalar("smoothing_length")?,
        kernel,
        voxel_size: (!voxel_size.is_nan()).then_some(voxel_size),
        porosity: r.scalar("porosity")?,
        flow_axis,
        buffer_layers: r.scalar::<u32>("buffer_layers")? as usize,
        source: r.string("source")?,
        units,
        report,
        grid,
    };
    scene.check().map_err(bad)?;
    Ok(scene)
}

/// Read the per-particle dataset `/particles/<name>` as `f64`, flattened (N or N×D values).
pub fn read_particle_field(path: &Path, name: &str) -> Result<Vec<f64>, IoError> {
    super::crash_guard::reading(path, || read_particle_field_unguarded(path, name))
}

fn read_particle_field_unguarded(path: &Path, name: &str) -> Result<Vec<f64>, IoError> {
    let file = open(path)?;
    let full = format!("particles/{name}");
    let ds = file
        .dataset(&full)
        .map_err(|_| IoError::format(path, format!("missing dataset `/{full}`")))?;
    check_storage(&ds, path, &format!("/{full}"), Some(MAX_COMPRESSION_RATIO))?;
    if ds.size() == 0 {
        return Ok(Vec::new());
    }
    ds.read_raw::<f64>().map_err(|e| {
        IoError::format(
            path,
            format!("dataset `/{full}` cannot be read as f64 ({e})"),
        )
    })
}

/// Every extra per-particle dataset (not one of the scene's own), in name order, typed by
/// its storage: u8 of shape (N) -> [`FieldData::U8`], f64 (N) -> `Scalar`, (N, D) -> `Vector`.
pub fn read_extra_fields(path: &Path) -> Result<Vec<(String, FieldData)>, IoError> {
    super::crash_guard::reading(path, || read_extra_fields_unguarded(path))
}

fn read_extra_fields_unguarded(path: &Path) -> Result<Vec<(String, FieldData)>, IoError> {
    let file = open(path)?;
    let group = file
        .group("particles")
        .map_err(|_| IoError::format(path, "missing group `/particles`"))?;
    let mut names = group.member_names().map_err(|e| IoError::read(path, e))?;
    names.sort();
    let mut out = Vec::new();
    for name in names
        .into_iter()
        .filter(|n| !CORE_FIELDS.contains(&n.as_str()))
    {
        let Ok(ds) = group.dataset(&name) else {
            continue;
        };
        let err =
            |e: hdf5::Error| IoError::format(path, format!("dataset `/particles/{name}`: {e}"));
        let desc = ds.dtype().and_then(|t| t.to_descriptor()).map_err(err)?;
        check_storage(
            &ds,
            path,
            &format!("/particles/{name}"),
            Some(MAX_COMPRESSION_RATIO),
        )?;
        let empty = ds.size() == 0;
        let field = match (desc, ds.ndim()) {
            (TypeDescriptor::Unsigned(IntSize::U1), 1) => FieldData::U8(if empty {
                Vec::new()
            } else {
                ds.read_raw::<u8>().map_err(err)?
            }),
            (TypeDescriptor::Float(FloatSize::U8), nd @ (1 | 2)) => {
                let v = if empty {
                    Vec::new()
                } else {
                    ds.read_raw::<f64>().map_err(err)?
                };
                if nd == 1 {
                    FieldData::Scalar(v)
                } else {
                    FieldData::Vector(v)
                }
            }
            (other, nd) => {
                return Err(IoError::format(
                    path,
                    format!(
                        "dataset `/particles/{name}` has type {other} with {nd} dimensions, \
                         expected u8 (N), f64 (N) or f64 (N, dim)"
                    ),
                ))
            }
        };
        out.push((name, field));
    }
    Ok(out)
}

/// Read the root attribute `name` (f64, integer or string) of `path`.
pub fn read_root_attr(path: &Path, name: &str) -> Result<AttrValue, IoError> {
    super::crash_guard::reading(path, || read_root_attr_unguarded(path, name))
}

fn read_root_attr_unguarded(path: &Path, name: &str) -> Result<AttrValue, IoError> {
    let r = Reader {
        path,
        file: open(path)?,
    };
    let a = r.attr(name)?;
    let desc = a
        .dtype()
        .and_then(|t| t.to_descriptor())
        .map_err(|e| IoError::format(path, format!("attribute `{name}`: {e}")))?;
    match desc {
        TypeDescriptor::Float(_) => r.scalar::<f64>(name).map(AttrValue::F64),
        TypeDescriptor::Unsigned(_) => r.scalar::<u64>(name).map(AttrValue::U64),
        TypeDescriptor::Integer(_) => {
            let v = r.scalar::<i64>(name)?;
            u64::try_from(v)
                .map(AttrValue::U64)
                .map_err(|_| IoError::format(path, format!("attribute `{name}` = {v} is negative")))
        }
        _ => r.string(name).map(AttrValue::Str),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene<const D: usize>() -> Scene<D> {
        let v = |s: f64| Vector::<D>::from_fn(|i, _| s + i as f64 * 0.25);
        let fluid = vec![v(0.1), v(0.2), v(0.3)];
        let solid = vec![v(1.0), v(1.5)];
        let mut normals = vec![Vector::<D>::zeros(); 2];
        normals[0][0] = 1.0;
        normals[1][D - 1] = -1.0;
        let particles = ParticleSet::from_parts(
            fluid,
            solid,
            normals,
            vec![0.5, 0.4, 0.3, -0.05, -0.15],
            1e-3,
        );
        let mut periodic = [false; D];
        periodic[0] = true;
        Scene {
            particles,
            domain: Domain::new(Vector::<D>::zeros(), Vector::<D>::repeat(2.0), periodic),
            spacing: 0.1,
            smoothing_length: 0.13,
            kernel: KernelKind::Quintic,
            voxel_size: if D == 2 { Some(2.5e-6) } else { None },
            porosity: 0.35,
            flow_axis: 0,
            buffer_layers: 3,
            source: "[image]\npath = \"rock.tif\"\n".into(),
            units: if D == 2 { Units::Reduced } else { Units::Si },
            report: MeshReport {
                relaxation_iterations: 42,
                relaxation_residual: 1e-4,
                wall_number_density_spread: 0.02,
                first_layer_max_offset: 0.1,
                first_layer_mean_offset: 0.05,
                solid_dropped: 7,
                fluid_removed_unconnected: 2,
                volume_removed_unconnected: 3e-9,
                connected_porosity: 0.33,
            },
            grid: (D == 3).then(|| VoxelGrid {
                dims: std::array::from_fn(|a| 4 + a),
                voxel_size: 0.5,
                origin: Vector::<D>::from_fn(|a, _| if a == 0 { 0.3 } else { 0.0 }),
                image_origin: Vector::<D>::repeat(1.5),
            }),
        }
    }

    /// Equal scenes; the grid compared as [`Scene::voxel_grid`] gives it, since a scene
    /// without one reads back with its default grid.
    fn assert_same<const D: usize>(a: &Scene<D>, b: &Scene<D>) {
        let without_grid = |s: &Scene<D>| Scene {
            grid: None,
            ..s.clone()
        };
        assert_eq!(without_grid(a), without_grid(b));
        assert_eq!(a.voxel_grid(), b.voxel_grid());
    }

    fn round_trip<const D: usize>() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("scene.h5");
        let s = scene::<D>();
        write_scene(&path, &s).unwrap();
        assert!(!dir.path().join("scene.h5.tmp").exists());
        assert_eq!(read_scene_dim(&path).unwrap(), D);
        assert_same(&s, &read_scene::<D>(&path).unwrap());
        assert_eq!(
            read_root_attr(&path, "format").unwrap(),
            AttrValue::Str(SCENE_FORMAT.into())
        );
        assert_eq!(
            read_root_attr(&path, "particles_solid").unwrap(),
            AttrValue::U64(2)
        );
        assert_eq!(
            read_root_attr(&path, "spacing").unwrap(),
            AttrValue::F64(0.1)
        );
    }

    #[test]
    fn round_trip_2d() {
        round_trip::<2>();
    }

    #[test]
    fn round_trip_3d() {
        round_trip::<3>();
    }

    #[test]
    fn empty_scene_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("empty.h5");
        let mut s = scene::<3>();
        s.particles = ParticleSet::default();
        write_scene(&path, &s).unwrap();
        assert_same(&s, &read_scene::<3>(&path).unwrap());
    }

    #[test]
    fn wrong_dimension_is_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s2.h5");
        write_scene(&path, &scene::<2>()).unwrap();
        let msg = read_scene::<3>(&path).unwrap_err().to_string();
        assert!(msg.contains("s2.h5") && msg.contains("dim"), "{msg}");
    }

    #[test]
    fn length_unit_is_stored_and_older_files_read_as_metres() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("reduced.h5");
        let velocity = vec![0.5; 10];
        let extras = StateExtras {
            fields: &[("velocity", FieldRef::Vector(&velocity))],
            ..StateExtras::default()
        };
        write_scene_with_fields(&path, &scene::<2>(), &extras).unwrap();
        assert_eq!(
            read_root_attr(&path, "length_unit").unwrap(),
            AttrValue::Str("reduced".into())
        );
        {
            let f = hdf5::File::open(&path).unwrap();
            let units = |ds: &str| {
                read_string_attr(&f.dataset(ds).unwrap().attr("units").unwrap()).unwrap()
            };
            assert_eq!(units("particles/velocity"), "length/time");
            assert_eq!(units("particles/volume"), "length^2");
            assert_eq!(units("particles/position"), "length");
        }
        assert_eq!(read_scene::<2>(&path).unwrap().units, Units::Reduced);
        // A file without the attribute, as written before it existed, is in metres.
        hdf5::File::open_rw(&path)
            .unwrap()
            .delete_attr("length_unit")
            .unwrap();
        assert_eq!(read_scene::<2>(&path).unwrap().units, Units::Si);
        // An unknown unit is refused by name.
        write_scene(&path, &scene::<2>()).unwrap();
        {
            let f = hdf5::File::open_rw(&path).unwrap();
            f.delete_attr("length_unit").unwrap();
            put_str(&f, "length_unit", "furlong").unwrap();
        }
        let msg = read_scene::<2>(&path).unwrap_err().to_string();
        assert!(
            msg.contains("reduced.h5") && msg.contains("length_unit") && msg.contains("furlong"),
            "{msg}"
        );
    }

    #[test]
    fn non_scene_and_newer_version_are_rejected() {
        let dir = tempfile::tempdir().unwrap();
        let other = dir.path().join("other.h5");
        {
            let f = hdf5::File::create(&other).unwrap();
            f.new_dataset::<f64>().shape(3).create("data").unwrap();
        }
        let msg = read_scene_dim(&other).unwrap_err().to_string();
        assert!(msg.contains("other.h5") && msg.contains("format"), "{msg}");

        let text = dir.path().join("text.h5");
        std::fs::write(&text, "not hdf5").unwrap();
        let msg = read_scene::<2>(&text).unwrap_err().to_string();
        assert!(msg.contains("text.h5"), "{msg}");

        let missing = dir.path().join("missing.h5");
        let msg = read_scene::<2>(&missing).unwrap_err().to_string();
        assert!(msg.contains("missing.h5"), "{msg}");

        let newer = dir.path().join("newer.h5");
        write_scene(&newer, &scene::<2>()).unwrap();
        {
            let f = hdf5::File::open_rw(&newer).unwrap();
            f.attr("version")
                .unwrap()
                .write_scalar(&(SCENE_VERSION + 1))
                .unwrap();
        }
        let msg = read_scene::<2>(&newer).unwrap_err().to_string();
        assert!(msg.contains("newer.h5"), "{msg}");
        assert!(
            msg.contains(&format!("version = {}", SCENE_VERSION + 1)),
            "{msg}"
        );
    }

    #[test]
    fn kinds_must_be_fluid_first() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("mixed.h5");
        write_scene(&path, &scene::<2>()).unwrap();
        {
            let f = hdf5::File::open_rw(&path).unwrap();
            f.dataset("particles/kind")
                .unwrap()
                .write_raw(&[0u8, 1, 0, 1, 1])
                .unwrap();
        }
        let msg = read_scene::<2>(&path).unwrap_err().to_string();
        assert!(
            msg.contains("mixed.h5") && msg.contains("/particles/kind"),
            "{msg}"
        );
        assert!(msg.contains("particle 2"), "{msg}");
    }

    #[test]
    fn extra_fields_and_attributes() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("state.h5");
        let s = scene::<3>();
        let pressure = [1.0, 2.0, 3.0, 4.0, 5.0];
        let velocity: Vec<f64> = (0..15).map(|i| i as f64 * 0.5).collect();
        let phase = [0u8, 1, 1, 0, 0];
        write_scene_with_fields(
            &path,
            &s,
            &StateExtras {
                attrs: &[
                    ("step", AttrValue::U64(100)),
                    ("time", AttrValue::F64(0.25)),
                    ("note", AttrValue::Str("run".into())),
                ],
                parameters: &[("viscosity_pa_s", AttrValue::F64(1e-3))],
                fields: &[
                    ("pressure", FieldRef::Scalar(&pressure)),
                    ("velocity", FieldRef::Vector(&velocity)),
                    ("phase", FieldRef::U8(&phase)),
                ],
                legends: &[("phase", "0 water, 1 oil")],
            },
        )
        .unwrap();
        {
            let f = hdf5::File::open(&path).unwrap();
            let text = |ds: &str, a: &str| {
                read_string_attr(&f.dataset(ds).unwrap().attr(a).unwrap()).unwrap()
            };
            assert_eq!(text("particles/velocity", "units"), "m/s");
            assert_eq!(text("particles/volume", "units"), "m^3");
            assert_eq!(text("particles/surface_distance", "units"), "m");
            assert_eq!(
                dataset_doc("number_density", 2, Units::Si).unwrap().0,
                "m^-2"
            );
            assert_eq!(
                dataset_doc("number_density", 2, Units::Reduced).unwrap().0,
                "length^-2"
            );
            assert_eq!(text("particles/phase", "legend"), "0 water, 1 oil");
            assert_eq!(text("particles/kind", "legend"), KIND_LEGEND);
            for name in f.group("particles").unwrap().member_names().unwrap() {
                let d = text(&format!("particles/{name}"), "description");
                assert!(!d.is_empty(), "{name}");
            }
            let mu: f64 = f
                .group("parameters")
                .unwrap()
                .attr("viscosity_pa_s")
                .unwrap()
                .read_scalar()
                .unwrap();
            assert_eq!(mu, 1e-3);
        }
        assert_same(&s, &read_scene::<3>(&path).unwrap());
        assert_eq!(read_particle_field(&path, "pressure").unwrap(), pressure);
        assert_eq!(read_particle_field(&path, "velocity").unwrap(), velocity);
        assert_eq!(read_root_attr(&path, "step").unwrap(), AttrValue::U64(100));
        assert_eq!(read_root_attr(&path, "time").unwrap(), AttrValue::F64(0.25));
        assert_eq!(
            read_root_attr(&path, "note").unwrap(),
            AttrValue::Str("run".into())
        );
        let extras = read_extra_fields(&path).unwrap();
        let names: Vec<&str> = extras.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["phase", "pressure", "velocity"]);
        assert_eq!(extras[0].1, FieldData::U8(phase.to_vec()));
        assert_eq!(extras[2].1, FieldData::Vector(velocity.clone()));

        let msg = read_particle_field(&path, "density")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("state.h5") && msg.contains("density"), "{msg}");
        let msg = read_root_attr(&path, "nothing").unwrap_err().to_string();
        assert!(msg.contains("state.h5") && msg.contains("nothing"), "{msg}");

        // Wrong lengths and reserved names are refused and leave nothing behind.
        let bad = dir.path().join("bad.h5");
        let with_fields = |fields: &[(&str, FieldRef)]| {
            write_scene_with_fields(
                &bad,
                &s,
                &StateExtras {
                    fields,
                    ..Default::default()
                },
            )
            .unwrap_err()
            .to_string()
        };
        let msg = with_fields(&[("velocity", FieldRef::Vector(&pressure))]);
        assert!(msg.contains("bad.h5") && msg.contains("velocity"), "{msg}");
        let msg = with_fields(&[("kind", FieldRef::U8(&phase))]);
        assert!(msg.contains("kind"), "{msg}");
        let msg = with_fields(&[("mystery", FieldRef::Scalar(&pressure))]);
        assert!(msg.contains("mystery") && msg.contains("units"), "{msg}");
        let err = write_scene_with_fields(
            &bad,
            &s,
            &StateExtras {
                attrs: &[("dim", AttrValue::U64(1))],
                ..Default::default()
            },
        );
        assert!(err.unwrap_err().to_string().contains("dim"));
        assert!(!bad.exists() && !dir.path().join("bad.h5.tmp").exists());
    }
}
