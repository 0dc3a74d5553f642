//! `porekit mesh` arguments. Every flag has a config-file key of the same name
//! (`--voxel-size` <-> `voxel-size = ...`); flags override the file.

use super::choices::{ArrayAxesArg, AxisArg, DtypeArg, EndianArg, KernelArg, LateralArg};
use super::{flags_over_config, rename, ConfigArgs, Origin};
use crate::io::image::{ArrayAxes, Endian, RawLayout};
use crate::kernel::KernelKind;
use crate::math::Axis;
use crate::pipeline::mesh::{Input, Lateral, MeshSettings};
use crate::volume::{SampleType, Segmentation};
use anyhow::{bail, Context};
use clap::Args;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Args, Debug, Default, Clone, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields)]
#[command(group = clap::ArgGroup::new("input").args(["image", "packing", "config"]).required(true).multiple(true))]
pub struct MeshArgs {
    /// Segmented image: PNG or TIFF (2D); multi-page TIFF (pages are z), folder of numbered
    /// slices, .npy, HDF5/NetCDF dataset `file.h5:/path` (or `file.nc:/var`), VTK ImageData
    /// .vti, NRRD .nrrd/.nhdr, MetaImage .mhd/.mha, or a raw file (with --dims, --dtype).
    /// Arrays (.npy, HDF5, NetCDF) are im[x, y, z] as in porespy (see --array-axes); bool
    /// volumes are True = pore.
    #[arg(long)]
    pub image: Option<PathBuf>,
    /// Generated grain packing (TOML).
    #[arg(long)]
    pub packing: Option<PathBuf>,
    /// TOML file whose keys are these flags' names.
    #[arg(long)]
    #[serde(skip)]
    pub config: Option<PathBuf>,
    /// Output scene (HDF5).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Replace an existing scene (and --vtk file); without it an existing output is refused.
    #[arg(long)]
    #[serde(default, skip_serializing)]
    pub force: bool,
    /// Refuse a scene estimated to need more memory than SIZE (bytes, or with K, M, G, T:
    /// powers of 1024) before meshing it. Default: 80 % of the RAM.
    #[arg(long, value_name = "SIZE")]
    #[serde(default, skip_serializing)]
    pub max_memory: Option<String>,
    /// Also write the scene as VTU for ParaView: at PATH, or without one beside the output
    /// (scene.vtu for -o scene.h5). Config key: `vtk = true` or `vtk = "PATH"`.
    #[arg(long, value_name = "PATH", num_args = 0..=1, default_missing_value = "",
          value_parser = parse_vtk)]
    #[serde(default, with = "vtk_key", skip_serializing_if = "Option::is_none")]
    pub vtk: Option<VtkOutput>,
    /// Voxel edge length (m). Default: from the file (ImageJ TIFF, .vti Spacing, NRRD,
    /// MetaImage); the flag wins when both are there.
    #[arg(long, value_name = "M")]
    pub voxel_size: Option<f64>,
    /// Value that is solid, every other value pore (repeatable). Default: bool volumes
    /// True = pore; numeric volumes must be binary, 0 = pore and the other value solid.
    #[arg(long = "solid-value", value_name = "N", allow_negative_numbers = true)]
    #[serde(default)]
    pub solid_value: Vec<i64>,
    /// Value that is pore, every other value solid (repeatable); e.g. 1 for a 0/1 image
    /// written by porespy.
    #[arg(long = "pore-value", value_name = "N", allow_negative_numbers = true)]
    #[serde(default)]
    pub pore_value: Vec<i64>,
    /// Values above T are solid, values at or below T pore (grey-level images).
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    pub threshold: Option<f64>,
    /// Axes of a .npy, HDF5 or NetCDF array [default: xyz]
    #[arg(long, value_enum, ignore_case = true)]
    pub array_axes: Option<ArrayAxesArg>,
    /// Crop in voxels, half-open ranges.
    #[arg(long, value_name = "x0:x1,y0:y1[,z0:z1]")]
    pub crop: Option<String>,
    /// Raw image dimensions (a raw file needs them).
    #[arg(long, value_name = "X,Y[,Z]")]
    pub dims: Option<String>,
    /// Raw image sample type [default: u8]
    #[arg(long, value_enum, ignore_case = true)]
    pub dtype: Option<DtypeArg>,
    /// Raw image byte order [default: little]
    #[arg(long, value_enum, ignore_case = true)]
    pub endian: Option<EndianArg>,
    /// Particles per voxel (spacing = voxel / K^(1/dim)) [default: 1]
    #[arg(long, value_name = "K")]
    pub particles_per_voxel: Option<f64>,
    /// Lateral (non-flow) axes: walls outside the image, or periodic [default: walls]
    #[arg(long, value_enum, ignore_case = true)]
    pub lateral: Option<LateralArg>,
    /// Flow axis [default: x]
    #[arg(long, value_enum, ignore_case = true)]
    pub axis: Option<AxisArg>,
    /// Old name of --axis.
    #[arg(long, value_enum, ignore_case = true, hide = true)]
    pub flow_axis: Option<AxisArg>,
    /// Pure-fluid layers added at both flow-axis ends. Default: kernel reach for images, 0
    /// for packings.
    #[arg(long, value_name = "N")]
    pub buffer: Option<usize>,
    /// Smoothing kernel [default: wendland-c2]
    #[arg(long, value_enum, ignore_case = true)]
    pub kernel: Option<KernelArg>,
    /// Smoothing length over particle spacing, in (0.5, 3]. Default: 1.3 (wendland-c2,
    /// cubic), 1.0 (quintic).
    #[arg(long, value_name = "RATIO")]
    pub smoothing_ratio: Option<f64>,
    /// Passes of a binomial filter applied to the image's signed distance: rounds staircases
    /// but shrinks convex grains by about passes/(2 R) voxels [default: 0]
    #[arg(long, value_name = "PASSES")]
    pub smooth: Option<usize>,
    /// Relaxation iteration cap (0 disables relaxation) [default: 200]
    #[arg(long, value_name = "N")]
    pub relax_iterations: Option<usize>,
    /// Relaxation stops when the RMS particle step falls below this many spacings
    /// [default: 0.002]
    #[arg(long, value_name = "T")]
    pub relax_tolerance: Option<f64>,
}

/// Where `--vtk` writes the scene's VTU.
#[derive(Clone, Debug, PartialEq)]
pub enum VtkOutput {
    /// The output's path with the extension .vtu (`--vtk` alone, `vtk = true`).
    BesideOutput,
    /// This path (`--vtk PATH`, `vtk = "PATH"`).
    At(PathBuf),
}

/// `--vtk`'s value: empty (the flag alone) or a path.
fn parse_vtk(text: &str) -> Result<VtkOutput, String> {
    Ok(if text.is_empty() {
        VtkOutput::BesideOutput
    } else {
        VtkOutput::At(PathBuf::from(text))
    })
}

/// The config key `vtk`: `true` (beside the output), `false` (none) or a path.
mod vtk_key {
    use super::VtkOutput;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    use std::path::PathBuf;

    #[derive(Serialize, Deserialize)]
    #[serde(untagged)]
    enum Key {
        Switch(bool),
        Path(PathBuf),
    }

    pub fn serialize<S: Serializer>(v: &Option<VtkOutput>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            None => s.serialize_none(),
            Some(VtkOutput::BesideOutput) => Key::Switch(true).serialize(s),
            Some(VtkOutput::At(p)) => Key::Path(p.clone()).serialize(s),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<VtkOutput>, D::Error> {
        Ok(match Key::deserialize(d)? {
            Key::Switch(false) => None,
            Key::Switch(true) => Some(VtkOutput::BesideOutput),
            Key::Path(p) => Some(VtkOutput::At(p)),
        })
    }
}

impl ConfigArgs for MeshArgs {
    fn move_renamed(&mut self, origin: &Origin) -> anyhow::Result<()> {
        rename(
            origin,
            ("--flow-axis", &mut self.flow_axis),
            ("--axis", &mut self.axis),
        )
    }
}

impl MeshArgs {
    /// Merge the config file (if any) under the flags and validate into settings.
    pub fn resolve(&self) -> anyhow::Result<MeshSettings> {
        let a = flags_over_config(self, self.config.as_deref())?;
        let output = a
            .output
            .clone()
            .context("no output file: give -o scene.h5 (or `output` in the config file)")?;
        let input = match (&a.image, &a.packing) {
            (Some(_), Some(_)) => bail!("give either --image or --packing, not both"),
            (None, None) => bail!("no input: give --image PATH or --packing FILE.toml"),
            (None, Some(p)) => Input::Packing(p.clone()),
            (Some(path), None) => {
                if let Some(v) = a.voxel_size {
                    if !(v.is_finite() && v > 0.0) {
                        bail!("--voxel-size must be a positive length in metres, got {v}");
                    }
                }
                let raw = match (&a.dims, a.dtype, a.endian) {
                    (Some(d), t, e) => Some(RawLayout {
                        dims: parse_list(d, "--dims")?,
                        dtype: t.map_or(SampleType::U8, SampleType::from),
                        endian: e.map_or(Endian::Little, Endian::from),
                    }),
                    (None, Some(_), _) => bail!("--dtype needs --dims (raw images only)"),
                    (None, None, Some(_)) => bail!("--endian needs --dims (raw images only)"),
                    (None, None, None) => None,
                };
                let array_axes = a.array_axes.map_or(ArrayAxes::Xyz, ArrayAxes::from);
                let crop = a.crop.as_deref().map(parse_crop).transpose()?;
                let ppv = a.particles_per_voxel.unwrap_or(1.0);
                if !(ppv.is_finite() && ppv > 0.0) {
                    bail!("--particles-per-voxel must be positive, got {ppv}");
                }
                Input::Image {
                    path: path.clone(),
                    raw,
                    array_axes,
                    voxel_size: a.voxel_size,
                    segmentation: segmentation(&a)?,
                    crop,
                    particles_per_voxel: ppv,
                }
            }
        };
        let lateral = a.lateral.map_or(Lateral::Walls, Lateral::from);
        let kernel = a.kernel.map_or(KernelKind::WendlandC2, KernelKind::from);
        let smoothing_ratio = a
            .smoothing_ratio
            .unwrap_or(if kernel == KernelKind::Quintic {
                1.0
            } else {
                1.3
            });
        if !(smoothing_ratio > 0.5 && smoothing_ratio <= 3.0) {
            bail!("--smoothing-ratio must lie in (0.5, 3], got {smoothing_ratio}");
        }
        let flow_axis = a.axis.map_or(Axis::X, Axis::from);
        let vtk = match &a.vtk {
            None => None,
            Some(VtkOutput::At(path)) => Some(path.clone()),
            Some(VtkOutput::BesideOutput) => Some(output.with_extension("vtu")),
        };
        if vtk.as_ref() == Some(&output) {
            bail!(
                "--vtk would write {} over the scene: give -o a .h5 name or --vtk PATH",
                output.display()
            );
        }
        let relax_tolerance = a.relax_tolerance.unwrap_or(2e-3);
        if !(relax_tolerance > 0.0 && relax_tolerance < 1.0) {
            bail!("--relax-tolerance must lie in (0, 1), got {relax_tolerance}");
        }
        Ok(MeshSettings {
            input,
            output,
            vtk,
            lateral,
            flow_axis,
            buffer: a.buffer,
            kernel,
            smoothing_ratio,
            smooth_passes: a.smooth.unwrap_or(0),
            relax_iterations: a.relax_iterations.unwrap_or(200),
            relax_tolerance,
            force: a.force,
            max_memory: a
                .max_memory
                .as_deref()
                .map(crate::pipeline::memory::parse_size)
                .transpose()?,
            source: toml::to_string(&a).unwrap_or_default(),
        })
    }
}

fn parse_list(text: &str, flag: &str) -> anyhow::Result<Vec<usize>> {
    let v: Result<Vec<usize>, _> = text.split(',').map(|s| s.trim().parse::<usize>()).collect();
    let v = v.map_err(|_| {
        anyhow::anyhow!("{flag} must be comma-separated positive integers, got {text:?}")
    })?;
    if !(2..=3).contains(&v.len()) || v.contains(&0) {
        bail!("{flag} needs 2 or 3 positive sizes, got {text:?}");
    }
    Ok(v)
}

/// The one segmentation rule the flags ask for, if any; two rules at once are an error.
fn segmentation(a: &MeshArgs) -> anyhow::Result<Option<Segmentation>> {
    let mut given = Vec::new();
    if !a.solid_value.is_empty() {
        given.push((
            "--solid-value",
            Segmentation::SolidValues(a.solid_value.clone()),
        ));
    }
    if !a.pore_value.is_empty() {
        given.push((
            "--pore-value",
            Segmentation::PoreValues(a.pore_value.clone()),
        ));
    }
    if let Some(t) = a.threshold {
        if !t.is_finite() {
            bail!("--threshold must be a finite number, got {t}");
        }
        given.push(("--threshold", Segmentation::Threshold(t)));
    }
    match given.len() {
        0 | 1 => Ok(given.pop().map(|(_, rule)| rule)),
        _ => bail!(
            "{} say how to segment the image in different ways: give one of them",
            given
                .iter()
                .map(|(f, _)| *f)
                .collect::<Vec<_>>()
                .join(" and ")
        ),
    }
}

/// `x0:x1,y0:y1[,z0:z1]` -> half-open voxel ranges.
fn parse_crop(text: &str) -> anyhow::Result<Vec<(usize, usize)>> {
    let bad =
        || anyhow::anyhow!("--crop must look like x0:x1,y0:y1[,z0:z1] with x0 < x1, got {text:?}");
    let ranges = text
        .split(',')
        .map(|part| {
            let (a, b) = part.split_once(':').ok_or_else(bad)?;
            let (a, b): (usize, usize) = (
                a.trim().parse().map_err(|_| bad())?,
                b.trim().parse().map_err(|_| bad())?,
            );
            if a >= b {
                return Err(bad());
            }
            Ok((a, b))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    if !(2..=3).contains(&ranges.len()) {
        return Err(bad());
    }
    Ok(ranges)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crop_parsing() {
        assert_eq!(parse_crop("0:10,5:7").unwrap(), vec![(0, 10), (5, 7)]);
        assert!(parse_crop("3:1,0:2").is_err());
        assert!(parse_crop("0:1").is_err());
    }

    #[test]
    fn flags_override_config_keys() {
        let flags = MeshArgs {
            voxel_size: Some(2.0),
            ..Default::default()
        };
        let file: MeshArgs =
            toml::from_str("voxel-size = 1.0\nimage = \"a.png\"\noutput = \"o.h5\"").unwrap();
        let merged = super::super::merge(&flags, &file).unwrap();
        assert_eq!(merged.voxel_size, Some(2.0));
        assert_eq!(merged.image.as_deref(), Some(std::path::Path::new("a.png")));
        assert!(toml::from_str::<MeshArgs>("voxel-sise = 1.0").is_err());
    }
}
