//! `porekit mesh` arguments. Every flag has a config-file key of the same name
//! (`--voxel-size` <-> `voxel-size = ...`); flags override the file.

use super::flags_over_config;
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
    /// Also write the scene as VTU for ParaView.
    #[arg(long)]
    pub vtk: Option<PathBuf>,
    /// Voxel edge length (m). Default: from the file (ImageJ TIFF, .vti Spacing, NRRD,
    /// MetaImage); the flag wins when both are there.
    #[arg(long)]
    pub voxel_size: Option<f64>,
    /// Value that is solid, every other value pore (repeatable). Default: bool volumes
    /// True = pore; numeric volumes must be binary, 0 = pore and the other value solid.
    #[arg(long = "solid-value", allow_negative_numbers = true)]
    #[serde(default)]
    pub solid_value: Vec<i64>,
    /// Value that is pore, every other value solid (repeatable); e.g. 1 for a 0/1 image
    /// written by porespy.
    #[arg(long = "pore-value", allow_negative_numbers = true)]
    #[serde(default)]
    pub pore_value: Vec<i64>,
    /// Values above T are solid, values at or below T pore (grey-level images).
    #[arg(long, allow_negative_numbers = true)]
    pub threshold: Option<f64>,
    /// Axes of a .npy, HDF5 or NetCDF array: xyz (im[x, y, z], porespy; default) or zyx
    /// (im[z, y, x], as tifffile and SimpleITK arrays are).
    #[arg(long)]
    pub array_axes: Option<String>,
    /// Crop in voxels: x0:x1,y0:y1[,z0:z1] (half-open).
    #[arg(long)]
    pub crop: Option<String>,
    /// Raw image dimensions X,Y[,Z].
    #[arg(long)]
    pub dims: Option<String>,
    /// Raw sample type: bool, u8, u16, u32, u64, i8, i16, i32, i64, f32, f64; default u8.
    #[arg(long)]
    pub dtype: Option<String>,
    /// Raw byte order: little (default) or big.
    #[arg(long)]
    pub endian: Option<String>,
    /// Particles per voxel (spacing = voxel / K^(1/dim)); default 1.
    #[arg(long)]
    pub particles_per_voxel: Option<f64>,
    /// Walls outside the image on the lateral axes, or periodic lateral axes; default walls.
    #[arg(long)]
    pub lateral: Option<String>,
    /// Flow axis x|y|z; default x.
    #[arg(long)]
    pub flow_axis: Option<String>,
    /// Pure-fluid layers added at both flow-axis ends; default kernel reach for images, 0 for packings.
    #[arg(long)]
    pub buffer: Option<usize>,
    /// Smoothing kernel: wendland-c2 (default), quintic, cubic.
    #[arg(long)]
    pub kernel: Option<String>,
    /// Smoothing length over particle spacing; default 1.3 (Wendland C2, cubic), 1.0 (quintic).
    #[arg(long)]
    pub smoothing_ratio: Option<f64>,
    /// Passes of a binomial filter applied to the image's signed distance: rounds staircases
    /// but shrinks convex grains by about passes/(2 R) voxels; default 0.
    #[arg(long)]
    pub smooth: Option<usize>,
    /// Relaxation iteration cap; default 200 (0 disables relaxation).
    #[arg(long)]
    pub relax_iterations: Option<usize>,
    /// Relaxation stops when the RMS particle step falls below this many spacings; default 2e-3.
    #[arg(long)]
    pub relax_tolerance: Option<f64>,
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
                let raw = match (&a.dims, &a.dtype, &a.endian) {
                    (Some(d), t, e) => Some(RawLayout {
                        dims: parse_list(d, "--dims")?,
                        dtype: parse_dtype(t.as_deref().unwrap_or("u8"))?,
                        endian: match e.as_deref() {
                            None => Endian::Little,
                            Some(e) => Endian::parse(e).with_context(|| {
                                format!("--endian must be little or big, got {e:?}")
                            })?,
                        },
                    }),
                    (None, Some(_), _) => bail!("--dtype needs --dims (raw images only)"),
                    (None, None, Some(_)) => bail!("--endian needs --dims (raw images only)"),
                    (None, None, None) => None,
                };
                let array_axes = match a.array_axes.as_deref() {
                    None => ArrayAxes::Xyz,
                    Some(t) => ArrayAxes::parse(t)
                        .with_context(|| format!("--array-axes must be xyz or zyx, got {t:?}"))?,
                };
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
        let lateral = match a.lateral.as_deref().unwrap_or("walls") {
            "walls" => Lateral::Walls,
            "periodic" => Lateral::Periodic,
            other => bail!("--lateral must be walls or periodic, got {other:?}"),
        };
        let kernel = match &a.kernel {
            None => KernelKind::WendlandC2,
            Some(k) => KernelKind::parse(k).with_context(|| {
                format!("--kernel must be wendland-c2, quintic or cubic, got {k:?}")
            })?,
        };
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
        let flow_axis = match a.flow_axis.as_deref() {
            None => Axis::X,
            Some(text) => Axis::parse(text)
                .with_context(|| format!("--flow-axis must be x, y or z, got {text:?}"))?,
        };
        let relax_tolerance = a.relax_tolerance.unwrap_or(2e-3);
        if !(relax_tolerance > 0.0 && relax_tolerance < 1.0) {
            bail!("--relax-tolerance must lie in (0, 1), got {relax_tolerance}");
        }
        Ok(MeshSettings {
            input,
            output,
            vtk: a.vtk.clone(),
            lateral,
            flow_axis,
            buffer: a.buffer,
            kernel,
            smoothing_ratio,
            smooth_passes: a.smooth.unwrap_or(0),
            relax_iterations: a.relax_iterations.unwrap_or(200),
            relax_tolerance,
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

fn parse_dtype(text: &str) -> anyhow::Result<SampleType> {
    SampleType::parse(text)
        .with_context(|| format!("--dtype must be one of {}, got {text:?}", SampleType::NAMES))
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
