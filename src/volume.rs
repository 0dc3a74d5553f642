//! Voxel volumes as read from image files, and their segmentation into pore and solid.
//!
//! A [`Volume`] holds one typed array of samples ([`Voxels`]) and, when the file states it,
//! the voxel size. Every array is indexed `[x, y, z]` (a 2D image has `nz = 1`) and, as
//! built by the readers, stored with x fastest in memory (Fortran layout); code that needs
//! the samples in x-fastest order iterates `array.t()` (see [`Voxels::x_fastest`]), which is
//! correct for any layout.
//!
//! [`Segmentation`] is the one rule that turns samples into solid or pore;
//! [`Segmentation::choose`] picks the default for a volume (bool: True = pore, the porespy
//! convention; numeric: binary 0 / nonzero = pore / solid) and refuses a non-binary volume
//! without an explicit rule. [`segment`] applies it.

use ndarray::{Array3, ShapeBuilder};
use std::collections::BTreeSet;
use std::fmt;

/// Sample type of a volume as stored in its file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SampleType {
    Bool,
    U8,
    U16,
    U32,
    U64,
    I8,
    I16,
    I32,
    I64,
    F32,
    F64,
}

impl SampleType {
    /// Bytes per sample in a raw stream (bool: one byte, 0 or 1).
    pub fn bytes(self) -> usize {
        match self {
            SampleType::Bool | SampleType::U8 | SampleType::I8 => 1,
            SampleType::U16 | SampleType::I16 => 2,
            SampleType::U32 | SampleType::I32 | SampleType::F32 => 4,
            SampleType::U64 | SampleType::I64 | SampleType::F64 => 8,
        }
    }

    /// Short name, as on the command line (`u8`, `i16`, `f32`, `bool`, ...).
    pub fn name(self) -> &'static str {
        match self {
            SampleType::Bool => "bool",
            SampleType::U8 => "u8",
            SampleType::U16 => "u16",
            SampleType::U32 => "u32",
            SampleType::U64 => "u64",
            SampleType::I8 => "i8",
            SampleType::I16 => "i16",
            SampleType::I32 => "i32",
            SampleType::I64 => "i64",
            SampleType::F32 => "f32",
            SampleType::F64 => "f64",
        }
    }

    /// Parse a short name or its numpy spelling (`uint8`, `float32`, ...).
    pub fn parse(text: &str) -> Option<Self> {
        Some(match text.trim().to_ascii_lowercase().as_str() {
            "bool" => SampleType::Bool,
            "u8" | "uint8" => SampleType::U8,
            "u16" | "uint16" => SampleType::U16,
            "u32" | "uint32" => SampleType::U32,
            "u64" | "uint64" => SampleType::U64,
            "i8" | "int8" => SampleType::I8,
            "i16" | "int16" => SampleType::I16,
            "i32" | "int32" => SampleType::I32,
            "i64" | "int64" => SampleType::I64,
            "f32" | "float32" => SampleType::F32,
            "f64" | "float64" => SampleType::F64,
            _ => return None,
        })
    }

    /// Every name [`SampleType::parse`] accepts, for messages.
    pub const NAMES: &'static str = "bool, u8, u16, u32, u64, i8, i16, i32, i64, f32, f64";
}

impl fmt::Display for SampleType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A sample value: compared and listed as `f64` (exact for every integer below 2^53).
pub trait Sample: Copy + Send + Sync + 'static {
    fn to_f64(self) -> f64;
}

macro_rules! impl_sample {
    ($($t:ty),*) => {$(
        impl Sample for $t {
            fn to_f64(self) -> f64 {
                self as f64
            }
        }
    )*};
}
impl_sample!(u8, u16, u32, u64, i8, i16, i32, i64, f32, f64);

impl Sample for bool {
    fn to_f64(self) -> f64 {
        if self {
            1.0
        } else {
            0.0
        }
    }
}

/// The samples of a volume, typed as in the file, indexed `[x, y, z]`.
#[derive(Clone, Debug, PartialEq)]
pub enum Voxels {
    Bool(Array3<bool>),
    U8(Array3<u8>),
    U16(Array3<u16>),
    U32(Array3<u32>),
    U64(Array3<u64>),
    I8(Array3<i8>),
    I16(Array3<i16>),
    I32(Array3<i32>),
    I64(Array3<i64>),
    F32(Array3<f32>),
    F64(Array3<f64>),
}

/// Run `$body` with `$a` bound to the array of whichever variant `$v` is.
macro_rules! with_voxels {
    ($v:expr, $a:ident => $body:expr) => {
        match $v {
            Voxels::Bool($a) => $body,
            Voxels::U8($a) => $body,
            Voxels::U16($a) => $body,
            Voxels::U32($a) => $body,
            Voxels::U64($a) => $body,
            Voxels::I8($a) => $body,
            Voxels::I16($a) => $body,
            Voxels::I32($a) => $body,
            Voxels::I64($a) => $body,
            Voxels::F32($a) => $body,
            Voxels::F64($a) => $body,
        }
    };
}

/// Build the same variant as `$v` from a function of its array.
macro_rules! map_voxels {
    ($v:expr, $a:ident => $body:expr) => {
        match $v {
            Voxels::Bool($a) => Voxels::Bool($body),
            Voxels::U8($a) => Voxels::U8($body),
            Voxels::U16($a) => Voxels::U16($body),
            Voxels::U32($a) => Voxels::U32($body),
            Voxels::U64($a) => Voxels::U64($body),
            Voxels::I8($a) => Voxels::I8($body),
            Voxels::I16($a) => Voxels::I16($body),
            Voxels::I32($a) => Voxels::I32($body),
            Voxels::I64($a) => Voxels::I64($body),
            Voxels::F32($a) => Voxels::F32($body),
            Voxels::F64($a) => Voxels::F64($body),
        }
    };
}

impl Voxels {
    /// `[nx, ny, nz]`.
    pub fn shape(&self) -> [usize; 3] {
        with_voxels!(self, a => { let s = a.shape(); [s[0], s[1], s[2]] })
    }

    /// The sample type.
    pub fn sample_type(&self) -> SampleType {
        match self {
            Voxels::Bool(_) => SampleType::Bool,
            Voxels::U8(_) => SampleType::U8,
            Voxels::U16(_) => SampleType::U16,
            Voxels::U32(_) => SampleType::U32,
            Voxels::U64(_) => SampleType::U64,
            Voxels::I8(_) => SampleType::I8,
            Voxels::I16(_) => SampleType::I16,
            Voxels::I32(_) => SampleType::I32,
            Voxels::I64(_) => SampleType::I64,
            Voxels::F32(_) => SampleType::F32,
            Voxels::F64(_) => SampleType::F64,
        }
    }

    /// Every sample as `f64`, x fastest, then y, then z (for tests and small images).
    pub fn x_fastest(&self) -> Vec<f64> {
        with_voxels!(self, a => a.t().iter().map(|v| v.to_f64()).collect())
    }

    /// The sub-volume `ranges` (half-open `[lo, hi)` per axis), x fastest in memory.
    pub fn crop(&self, ranges: [(usize, usize); 3]) -> Voxels {
        use ndarray::s;
        let [(x0, x1), (y0, y1), (z0, z1)] = ranges;
        map_voxels!(self, a => fortran(a.slice(s![x0..x1, y0..y1, z0..z1]).to_owned()))
    }

    /// Up to `limit` distinct values in ascending order, and whether there are more.
    /// NaN samples are listed as NaN once, last.
    pub fn distinct_values(&self, limit: usize) -> (Vec<f64>, bool) {
        let mut seen = BTreeSet::new();
        let mut nan = false;
        let more = with_voxels!(self, a => {
            let mut more = false;
            for v in a.iter() {
                let v = v.to_f64();
                if v.is_nan() {
                    nan = true;
                } else if seen.insert(OrderedF64(v)) && seen.len() > limit {
                    more = true;
                    break;
                }
            }
            more
        });
        let mut values: Vec<f64> = seen.into_iter().take(limit).map(|v| v.0).collect();
        if nan && values.len() < limit {
            values.push(f64::NAN);
        }
        (values, more)
    }
}

/// An array indexed `[x, y, z]` stored with x fastest (Fortran layout), copying only if the
/// layout differs.
pub fn fortran<T: Clone>(a: Array3<T>) -> Array3<T> {
    if a.t().is_standard_layout() {
        return a;
    }
    // Reversed axes are [z, y, x]; in standard layout x is fastest. Reverse back.
    a.reversed_axes()
        .as_standard_layout()
        .into_owned()
        .reversed_axes()
}

/// An `[x, y, z]` array from samples stored x fastest.
pub fn from_x_fastest<T>(shape: [usize; 3], data: Vec<T>) -> Option<Array3<T>> {
    Array3::from_shape_vec((shape[0], shape[1], shape[2]).f(), data).ok()
}

/// Total order on non-NaN `f64` for the distinct-value set.
#[derive(Clone, Copy, PartialEq)]
struct OrderedF64(f64);
impl Eq for OrderedF64 {}
impl PartialOrd for OrderedF64 {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for OrderedF64 {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// Voxel edge lengths stated by a file, and where in the file they were found.
#[derive(Clone, Debug, PartialEq)]
pub struct VoxelSize {
    /// Edge lengths along x, y, z (m); z is 0 for a 2D image.
    pub metres: [f64; 3],
    /// What in the file gave them (e.g. "ImageJ metadata", "VTI Spacing").
    pub from: String,
}

impl VoxelSize {
    /// The one edge length if the voxels are cubes (squares in 2D) to 1 part in 10^6.
    pub fn isotropic(&self, dim: usize) -> Option<f64> {
        let a = self.metres[0];
        let same = self.metres[1..dim]
            .iter()
            .all(|&b| (b - a).abs() <= 1e-6 * a.abs());
        (same && a.is_finite() && a > 0.0).then_some(a)
    }
}

/// A volume read from a file.
#[derive(Clone, Debug, PartialEq)]
pub struct Volume {
    pub voxels: Voxels,
    /// 2 or 3; a 2D image has `nz = 1`.
    pub dim: usize,
    /// The voxel size the file states, if any.
    pub voxel_size: Option<VoxelSize>,
}

impl Volume {
    /// `[nx, ny]` or `[nx, ny, nz]`.
    pub fn dims(&self) -> Vec<usize> {
        self.voxels.shape()[..self.dim].to_vec()
    }

    /// A 2D volume from a 3D one of a single z layer, or the volume itself.
    pub fn squeeze_z(mut self) -> Volume {
        if self.dim == 3 && self.voxels.shape()[2] == 1 {
            self.dim = 2;
            if let Some(v) = &mut self.voxel_size {
                v.metres[2] = 0.0;
            }
        }
        self
    }
}

/// How samples become solid or pore.
#[derive(Clone, Debug, PartialEq)]
pub enum Segmentation {
    /// A bool volume: True is pore, False solid (porespy's convention).
    BoolTruePore,
    /// A binary numeric volume: 0 is pore, the other value solid.
    ZeroPore,
    /// These values are solid, every other value pore.
    SolidValues(Vec<i64>),
    /// These values are pore, every other value solid.
    PoreValues(Vec<i64>),
    /// Values above the threshold are solid, values at or below it pore.
    Threshold(f64),
}

impl fmt::Display for Segmentation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let list = |v: &[i64]| {
            v.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        };
        match self {
            Segmentation::BoolTruePore => {
                f.write_str("bool volume: True = pore, False = solid (porespy convention)")
            }
            Segmentation::ZeroPore => f.write_str("0 = pore, nonzero = solid"),
            Segmentation::SolidValues(v) => write!(f, "solid = {}, the rest pore", list(v)),
            Segmentation::PoreValues(v) => write!(f, "pore = {}, the rest solid", list(v)),
            Segmentation::Threshold(t) => write!(f, "above {t} = solid, at or below = pore"),
        }
    }
}

/// Why a volume cannot be segmented.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SegmentError {
    /// More than two distinct values, or two of which none is 0, and no rule given.
    #[error(
        "{sample} image with the values {}: not a binary 0 = pore / nonzero = solid image; \
         say how to segment it with --solid-value N, --pore-value N or --threshold T",
        list_values(.values, *.more)
    )]
    NotBinary {
        sample: SampleType,
        values: Vec<f64>,
        more: bool,
    },
    /// A value named by `--solid-value` / `--pore-value` occurs nowhere in the volume.
    #[error("{flag} {value} does not occur in the image (values: {})", list_values(.values, *.more))]
    ValueAbsent {
        flag: &'static str,
        value: i64,
        values: Vec<f64>,
        more: bool,
    },
    /// `--threshold` on a bool volume.
    #[error("--threshold does not apply to a bool image (True/False); use --solid-value 1 or --pore-value 1")]
    ThresholdOfBool,
    /// A threshold that is not a finite number.
    #[error("--threshold must be a finite number, got {0}")]
    BadThreshold(f64),
    #[error("no solid voxels (with {0}); nothing to mesh")]
    NoSolid(Segmentation),
    #[error("no pore voxels (with {0}); nothing can flow")]
    NoPore(Segmentation),
}

/// How many distinct values error messages list.
const LISTED_VALUES: usize = 12;

fn list_values(values: &[f64], more: bool) -> String {
    let mut text = values
        .iter()
        .map(|v| v.to_string())
        .collect::<Vec<_>>()
        .join(", ");
    if more {
        text.push_str(", …");
    }
    text
}

impl Segmentation {
    /// The rule for `volume`: `given` if the user gave one (checked against the volume), else
    /// the default, True = pore for bool volumes and 0 = pore / nonzero = solid for numeric
    /// volumes whose values are 0 and at most one other. Any other volume is refused.
    pub fn choose(volume: &Volume, given: Option<&Segmentation>) -> Result<Self, SegmentError> {
        let is_bool = volume.voxels.sample_type() == SampleType::Bool;
        let (values, more) = volume.voxels.distinct_values(LISTED_VALUES);
        let Some(given) = given else {
            if is_bool {
                return Ok(Segmentation::BoolTruePore);
            }
            // One value (then one phase is missing, reported by `segment`), or 0 and one other.
            let binary =
                !more && (values.len() == 1 || (values.len() == 2 && values.contains(&0.0)));
            return if binary {
                Ok(Segmentation::ZeroPore)
            } else {
                Err(SegmentError::NotBinary {
                    sample: volume.voxels.sample_type(),
                    values,
                    more,
                })
            };
        };
        let absent = |flag, wanted: &[i64]| {
            // With more distinct values than listed, look the value up in the volume itself.
            for &value in wanted {
                let found = if more {
                    contains(&volume.voxels, value as f64)
                } else {
                    values.contains(&(value as f64))
                };
                if !found {
                    return Err(SegmentError::ValueAbsent {
                        flag,
                        value,
                        values: values.clone(),
                        more,
                    });
                }
            }
            Ok(())
        };
        match given {
            Segmentation::SolidValues(v) => absent("--solid-value", v)?,
            Segmentation::PoreValues(v) => absent("--pore-value", v)?,
            Segmentation::Threshold(t) => {
                if is_bool {
                    return Err(SegmentError::ThresholdOfBool);
                }
                if !t.is_finite() {
                    return Err(SegmentError::BadThreshold(*t));
                }
            }
            Segmentation::BoolTruePore | Segmentation::ZeroPore => {}
        }
        Ok(given.clone())
    }
}

fn contains(voxels: &Voxels, value: f64) -> bool {
    with_voxels!(voxels, a => a.iter().any(|v| v.to_f64() == value))
}

/// A segmented volume: the solid mask x fastest, and its pore fraction.
#[derive(Clone, Debug, PartialEq)]
pub struct Segmented {
    /// `[nx, ny]` or `[nx, ny, nz]`.
    pub dims: Vec<usize>,
    /// `true` = solid, x fastest, then y, then z.
    pub solid: Vec<bool>,
    /// Pore voxels over all voxels.
    pub porosity: f64,
}

/// Apply `rule` (from [`Segmentation::choose`]) to `volume`. Refuses an all-solid or
/// all-pore result.
pub fn segment(volume: &Volume, rule: &Segmentation) -> Result<Segmented, SegmentError> {
    let solid: Vec<bool> = with_voxels!(&volume.voxels, a => {
        let is_solid = |v: f64| match rule {
            Segmentation::BoolTruePore => v == 0.0,
            Segmentation::ZeroPore => v != 0.0,
            Segmentation::SolidValues(s) => s.iter().any(|&x| x as f64 == v),
            Segmentation::PoreValues(p) => !p.iter().any(|&x| x as f64 == v),
            Segmentation::Threshold(t) => v > *t,
        };
        a.t().iter().map(|v| is_solid(v.to_f64())).collect()
    });
    let n_solid = solid.iter().filter(|&&b| b).count();
    if n_solid == 0 {
        return Err(SegmentError::NoSolid(rule.clone()));
    }
    if n_solid == solid.len() {
        return Err(SegmentError::NoPore(rule.clone()));
    }
    Ok(Segmented {
        dims: volume.dims(),
        porosity: (solid.len() - n_solid) as f64 / solid.len() as f64,
        solid,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn volume(voxels: Voxels) -> Volume {
        Volume {
            voxels,
            dim: 3,
            voxel_size: None,
        }
    }

    /// 3 × 2 × 2 with x fastest: 0..12.
    fn ramp() -> Array3<u8> {
        from_x_fastest([3, 2, 2], (0..12).collect()).unwrap()
    }

    #[test]
    fn arrays_are_x_y_z_with_x_fastest() {
        let a = ramp();
        assert_eq!(a[[2, 0, 0]], 2);
        assert_eq!(a[[0, 1, 0]], 3);
        assert_eq!(a[[0, 0, 1]], 6);
        let v = Voxels::U8(a);
        assert_eq!(v.x_fastest(), (0..12).map(f64::from).collect::<Vec<_>>());
        // A C-order copy holds the same voxels; fortran() restores the memory order.
        let c = ramp().as_standard_layout().into_owned();
        let f = fortran(c);
        assert_eq!(
            f.as_slice_memory_order().unwrap(),
            &(0..12).collect::<Vec<u8>>()[..]
        );
    }

    #[test]
    fn crop_keeps_the_voxels_of_the_range() {
        let v = Voxels::U8(ramp());
        let c = v.crop([(1, 3), (1, 2), (0, 2)]);
        assert_eq!(c.shape(), [2, 1, 2]);
        assert_eq!(c.x_fastest(), vec![4.0, 5.0, 10.0, 11.0]);
    }

    #[test]
    fn bool_volumes_are_true_pore_by_default() {
        let a = from_x_fastest([2, 2, 1], vec![true, true, true, false]).unwrap();
        let vol = volume(Voxels::Bool(a));
        let rule = Segmentation::choose(&vol, None).unwrap();
        assert_eq!(rule, Segmentation::BoolTruePore);
        let seg = segment(&vol, &rule).unwrap();
        assert_eq!(seg.solid, vec![false, false, false, true]);
        assert_eq!(seg.porosity, 0.75);
        // --solid-value 1 turns the convention round.
        let flipped = Segmentation::choose(&vol, Some(&Segmentation::SolidValues(vec![1])));
        let seg = segment(&vol, &flipped.unwrap()).unwrap();
        assert_eq!(seg.porosity, 0.25);
        assert_eq!(
            Segmentation::choose(&vol, Some(&Segmentation::Threshold(0.5))),
            Err(SegmentError::ThresholdOfBool)
        );
    }

    #[test]
    fn binary_numeric_volumes_are_zero_pore() {
        let a = from_x_fastest([4, 1, 1], vec![0i16, 7, 7, 0]).unwrap();
        let vol = volume(Voxels::I16(a));
        let rule = Segmentation::choose(&vol, None).unwrap();
        assert_eq!(rule, Segmentation::ZeroPore);
        assert_eq!(segment(&vol, &rule).unwrap().porosity, 0.5);
    }

    #[test]
    fn non_binary_volumes_need_a_rule() {
        let a = from_x_fastest([5, 1, 1], vec![0u16, 100, 200, 100, 0]).unwrap();
        let vol = volume(Voxels::U16(a));
        let err = Segmentation::choose(&vol, None).unwrap_err();
        assert_eq!(
            err,
            SegmentError::NotBinary {
                sample: SampleType::U16,
                values: vec![0.0, 100.0, 200.0],
                more: false
            }
        );
        let msg = err.to_string();
        assert!(
            msg.contains("0, 100, 200") && msg.contains("--threshold"),
            "{msg}"
        );
        // Two values without a 0 are not binary 0 / nonzero either.
        let b = from_x_fastest([2, 1, 1], vec![1u8, 2]).unwrap();
        assert!(Segmentation::choose(&volume(Voxels::U8(b)), None).is_err());

        let pore = Segmentation::choose(&vol, Some(&Segmentation::PoreValues(vec![0, 100])));
        assert_eq!(
            segment(&vol, &pore.unwrap()).unwrap().solid,
            vec![false, false, true, false, false]
        );
        let t = Segmentation::choose(&vol, Some(&Segmentation::Threshold(50.0))).unwrap();
        assert_eq!(segment(&vol, &t).unwrap().porosity, 0.4);
        let absent = Segmentation::choose(&vol, Some(&Segmentation::SolidValues(vec![7])));
        assert!(matches!(
            absent,
            Err(SegmentError::ValueAbsent { value: 7, .. })
        ));
    }

    #[test]
    fn many_values_are_listed_up_to_a_limit() {
        let a = from_x_fastest([40, 1, 1], (0..40).map(|i| i as f32 * 0.5).collect()).unwrap();
        let vol = volume(Voxels::F32(a));
        let (values, more) = vol.voxels.distinct_values(LISTED_VALUES);
        assert_eq!(values.len(), LISTED_VALUES);
        assert!(more);
        let msg = Segmentation::choose(&vol, None).unwrap_err().to_string();
        assert!(msg.contains("f32") && msg.contains("…"), "{msg}");
        // A value beyond the listed ones is still found.
        let rule = Segmentation::choose(&vol, Some(&Segmentation::SolidValues(vec![19])));
        assert_eq!(
            segment(&vol, &rule.unwrap())
                .unwrap()
                .solid
                .iter()
                .filter(|&&s| s)
                .count(),
            1
        );
    }

    #[test]
    fn one_phase_volumes_are_refused() {
        let a = from_x_fastest([3, 1, 1], vec![0u8; 3]).unwrap();
        let vol = volume(Voxels::U8(a));
        let rule = Segmentation::choose(&vol, None).unwrap();
        assert!(segment(&vol, &rule)
            .unwrap_err()
            .to_string()
            .contains("no solid"));
    }
}
