//! The fixed choices of the command line as `clap::ValueEnum`s, so `--help` lists them and a
//! wrong value is refused by clap with the possible values. The same names are the config
//! file's values (serde, kebab-case). Each converts into the library type it stands for; the
//! library stays free of clap.

use crate::io::image::{ArrayAxes, Endian};
use crate::kernel::KernelKind;
use crate::math::Axis;
use crate::pipeline::mesh::Lateral;
use crate::pipeline::relperm::Process;
use crate::solvers::params::DensityMethod;
use crate::solvers::FlowSolverKind;
use crate::volume::SampleType;
use serde::{Deserialize, Serialize};

/// A command-line choice: the enum (variants with their help and extra spellings) and its
/// conversion into the library type.
macro_rules! choice {
    (
        $(#[$meta:meta])*
        $name:ident => $target:ty {
            $( $(#[doc = $doc:literal])* $variant:ident $([$($alias:literal),+])? => $to:expr ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
        #[serde(rename_all = "kebab-case")]
        pub enum $name {
            $(
                $(#[doc = $doc])*
                $($(#[value(alias = $alias)] #[serde(alias = $alias)])+)?
                $variant,
            )+
        }

        impl From<$name> for $target {
            fn from(choice: $name) -> Self {
                match choice {
                    $($name::$variant => $to,)+
                }
            }
        }
    };
}

choice! {
    /// A scene's flow axis.
    AxisArg => Axis {
        X ["0"] => Axis::X,
        Y ["1"] => Axis::Y,
        Z ["2"] => Axis::Z,
    }
}

choice! {
    /// The drive axis of `porekit flow`: one axis, or every periodic one.
    DriveAxis => String {
        X ["0"] => "x".into(),
        Y ["1"] => "y".into(),
        Z ["2"] => "z".into(),
        /// Every periodic axis: the permeability tensor.
        All => "all".into(),
    }
}

choice! {
    /// Smoothing kernel.
    KernelArg => KernelKind {
        /// Wendland C2, support 2h.
        WendlandC2 => KernelKind::WendlandC2,
        /// Quintic spline, support 3h (the source papers' kernel).
        Quintic => KernelKind::Quintic,
        /// Cubic spline, support 2h.
        Cubic => KernelKind::Cubic,
    }
}

choice! {
    /// What bounds the lateral (non-flow) axes.
    LateralArg => Lateral {
        /// Solid walls outside the image.
        Walls => Lateral::Walls,
        /// Periodic lateral axes.
        Periodic => Lateral::Periodic,
    }
}

choice! {
    /// Index order of an array container.
    ArrayAxesArg => ArrayAxes {
        /// im[x, y, z], as porespy.
        Xyz => ArrayAxes::Xyz,
        /// im[z, y, x], as tifffile and SimpleITK arrays.
        Zyx => ArrayAxes::Zyx,
    }
}

choice! {
    /// Byte order of a raw image.
    EndianArg => Endian {
        Little ["le"] => Endian::Little,
        Big ["be"] => Endian::Big,
    }
}

choice! {
    /// Sample type of a raw image.
    DtypeArg => SampleType {
        Bool => SampleType::Bool,
        U8 ["uint8"] => SampleType::U8,
        U16 ["uint16"] => SampleType::U16,
        U32 ["uint32"] => SampleType::U32,
        U64 ["uint64"] => SampleType::U64,
        I8 ["int8"] => SampleType::I8,
        I16 ["int16"] => SampleType::I16,
        I32 ["int32"] => SampleType::I32,
        I64 ["int64"] => SampleType::I64,
        F32 ["float32"] => SampleType::F32,
        F64 ["float64"] => SampleType::F64,
    }
}

choice! {
    /// Single-phase flow solver.
    SolverArg => FlowSolverKind {
        /// Particles frozen, the steady Stokes system solved directly (creeping flow).
        Steady => FlowSolverKind::Steady,
        /// Weakly compressible SPH advanced in time (any Reynolds number).
        Lagrangian => FlowSolverKind::Lagrangian,
    }
}

choice! {
    /// How the number density is computed.
    DensityMethodArg => DensityMethod {
        /// Integrated from the continuity equation.
        Continuity => DensityMethod::Continuity,
        /// Summed over the neighbours.
        Summation => DensityMethod::Summation,
    }
}

choice! {
    /// The two-phase experiment.
    ProcessArg => Process {
        /// The non-wetting fluid invades from the inlet buffer.
        Drainage => Process::Drainage,
        /// The wetting fluid invades from the inlet buffer.
        Imbibition => Process::Imbibition,
        /// Periodic co-current flow at fixed saturations.
        SteadyState => Process::SteadyState,
    }
}
