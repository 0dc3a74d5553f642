//! Run time versus error: permeability of the validation cases (plane Poiseuille slit, square
//! cylinder array, simple-cubic sphere array; docs/validation.md) at
//! several resolutions, each run to steady state with the default `RunSpec` tolerance.
//!
//! `cargo run --release --example convergence -- OUT [CASE...]`
//!
//! Cases: `slit` (2D plane Poiseuille, built in-process by `seeding::SlitScene`),
//! `cylinders` (2D square array, c = 0.2) and `spheres` (3D simple-cubic array, c = 0.125);
//! the arrays go through the user's path, a voxelised image meshed and run by the `porekit`
//! binary (`$POREKIT_BIN`, or `$PORKEIT_BIN`, default `target/release/porekit`), as in
//! `tests/flow_arrays.rs`. With no CASE all three run.
//!
//! Writes `OUT/convergence.csv`, `OUT/convergence.svg` and `.png` (log10 |error| against
//! log10 wall time)
//! and prints a markdown table. Wall time is measured around mesh + flow (for the arrays:
//! both `porekit` processes, file output included).

#[path = "../tests/common/arrays.rs"]
mod arrays;
use arrays::array_image;
use porekit::io::image::{write_png, write_tiff_stack};
use porekit::io::plot::{write_figure, Axis, Figure, Panel, Series, Style};
use porekit::kernel::{Kernel, KernelKind};
use porekit::seeding::SlitScene;
use porekit::solvers::integrator::FlowSolver;
use porekit::solvers::plan::{plan_run, RunSpec};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Slit aperture, kinematic viscosity and Stokes drive (the linearity test of
/// `tests/flow_slit.rs`).
const SLIT_B: f64 = 12.0;
const SLIT_NU: f64 = 0.25;
const SLIT_G: f64 = 1e-5;
const SLIT_N: [usize; 5] = [8, 12, 16, 24, 32];

/// Square cylinder array c = 0.2: k/L^2 from Sangani & Acrivos Table 1.
const CYL_C: f64 = 0.2;
const CYL_REF: f64 = 1.9406e-2;
const CYL_N: [usize; 4] = [20, 30, 40, 50];

/// Simple-cubic sphere array c = 0.125: k/L^2 from Zick & Homsy Table 2.
const SPH_C: f64 = 0.125;
const SPH_REF: f64 = 3.9850e-2;
const SPH_N: [usize; 5] = [12, 16, 20, 24, 28];

/// Voxel size of the array images (m), as in `tests/flow_arrays.rs`.
const VOXEL: f64 = 1e-5;

struct Row {
    case: &'static str,
    /// Particles across the aperture (slit) or voxels per cell edge (arrays).
    resolution: usize,
    fluid: usize,
    steps: usize,
    wall: f64,
    /// k / L^2 with L the aperture (slit) or the cell edge (arrays).
    k_reduced: f64,
    reference: f64,
    /// Arrays: solid fraction of the voxelised image, and the reference moved from the nominal
    /// `c` to it with the dilute series (`k_ref * series(c_image) / series(c)`).
    image: Option<(f64, f64)>,
    converged: bool,
}

impl Row {
    /// Signed error against the reference (%).
    fn error_pct(&self) -> f64 {
        100.0 * (self.k_reduced / self.reference - 1.0)
    }

    /// Signed error against the reference moved to the image's solid fraction (%).
    fn image_error_pct(&self) -> Option<f64> {
        self.image
            .map(|(_, k_ref)| 100.0 * (self.k_reduced / k_ref - 1.0))
    }
}

/// k/L^2 of a square cylinder array from the dilute series of Hasimoto / Sangani & Acrivos
/// (1.5 % off the table at c = 0.2, used only for its slope in c).
fn cylinders_series(c: f64) -> f64 {
    (-0.5 * c.ln() - 0.738 + c - 0.887 * c * c + 2.038 * c.powi(3)) / (4.0 * std::f64::consts::PI)
}

/// k/L^2 of a simple-cubic sphere array from the dilute series for 1/K (within 0.1 % of Zick & Homsy up to c = 0.125), `k/L^2 = (1/K) L / (6 pi a)`.
fn spheres_series(c: f64) -> f64 {
    let inv_k = 1.0 - 1.7601 * c.cbrt() + c - 1.5593 * c * c + 3.9799 * c.powf(8.0 / 3.0)
        - 3.0734 * c.powf(10.0 / 3.0);
    let a_over_l = (3.0 * c / (4.0 * std::f64::consts::PI)).cbrt();
    inv_k / (6.0 * std::f64::consts::PI * a_over_l)
}

/// 2D slit of aperture `SLIT_B` with `n` particles across, periodic along x.
fn slit(n: usize) -> Row {
    let dx = SLIT_B / n as f64;
    let ratio = 1.3;
    let kernel = Kernel::new(KernelKind::WendlandC2, ratio * dx, 2);
    // The periodic edge must exceed twice the neighbour range (support + skin, the skin being
    // 0.3 h in `plan_run`), or `FlowSolver::new` refuses it; keep at least 8 spacings and
    // 2.2 supports.
    let range = kernel.support + 0.3 * kernel.h;
    let cells = [8.0, 2.2 * kernel.support / dx, 2.0 * range / dx + 1.0]
        .into_iter()
        .fold(0.0, f64::max)
        .ceil();
    let spec = RunSpec {
        density: 1.0,
        viscosity: SLIT_NU,
        acceleration: Some(SLIT_G),
        ..RunSpec::default()
    };
    let start = Instant::now();
    let scene = SlitScene {
        smoothing_ratio: ratio,
        ..SlitScene::new(SLIT_B, cells * dx, dx)
    }
    .build::<2>()
    .unwrap_or_else(|e| panic!("slit mesh at n = {n}: {e}"));
    let (flow, ctl) = plan_run(&scene, &spec, 0);
    let mut solver = FlowSolver::new(&scene, flow)
        .unwrap_or_else(|e| panic!("slit flow set-up at n = {n}: {e}"));
    let out = solver
        .run_to_steady(&ctl, |_, _| std::ops::ControlFlow::Continue(()))
        .unwrap_or_else(|e| panic!("slit flow at n = {n}: {e}"));
    let wall = start.elapsed().as_secs_f64();
    // Porosity 1 (the domain is the open slit): U_D is the mean velocity, k = nu U / g.
    let k = SLIT_NU * solver.darcy_velocity()[0] / SLIT_G;
    Row {
        case: "slit-2d",
        resolution: n,
        fluid: scene.particles.n_fluid,
        steps: solver.steps,
        wall,
        k_reduced: k / (SLIT_B * SLIT_B),
        reference: 1.0 / 12.0,
        image: None,
        converged: out.converged,
    }
}

fn porekit_bin() -> PathBuf {
    std::env::var_os("POREKIT_BIN")
        .or_else(|| std::env::var_os("PORKEIT_BIN"))
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("target/release/porekit"))
}

/// The number after `"key":` in the flat, pretty-printed `flow.json`.
fn json_field(text: &str, key: &str) -> Option<String> {
    let pat = format!("\"{key}\":");
    let rest = text[text.find(&pat)? + pat.len()..].trim_start();
    let end = rest.find([',', '\n', '}']).unwrap_or(rest.len());
    Some(rest[..end].trim().to_string())
}

fn run_porekit(bin: &Path, args: &[&std::ffi::OsStr]) {
    let status = Command::new(bin)
        .args(args)
        .status()
        .unwrap_or_else(|e| panic!("cannot run {}: {e}", bin.display()));
    assert!(
        status.success(),
        "{} {args:?} failed: {status}",
        bin.display()
    );
}

/// Periodic array cell of `n` voxels through `porekit mesh` and `porekit flow`.
fn array(case: &'static str, dim: usize, c: f64, n: usize, reference: f64, work: &Path) -> Row {
    let dir = work.join(format!("{case}-{n}"));
    std::fs::create_dir_all(&dir).unwrap();
    let img = array_image(dim, c, n);
    let c_image = img.data.iter().filter(|&&v| v > 0).count() as f64 / img.n_voxels() as f64;
    let series = if dim == 3 {
        spheres_series
    } else {
        cylinders_series
    };
    let file = dir.join(if dim == 3 { "cell.tif" } else { "cell.png" });
    if dim == 3 {
        write_tiff_stack(&file, &img).unwrap();
    } else {
        write_png(&file, &img).unwrap();
    }
    let bin = porekit_bin();
    let scene = dir.join("cell.h5");
    let flow = dir.join("flow");
    let start = Instant::now();
    run_porekit(
        &bin,
        &[
            "-q".as_ref(),
            "mesh".as_ref(),
            "--image".as_ref(),
            file.as_os_str(),
            "--voxel-size".as_ref(),
            format!("{VOXEL:e}").as_ref(),
            "--lateral".as_ref(),
            "periodic".as_ref(),
            "--buffer".as_ref(),
            "0".as_ref(),
            "-o".as_ref(),
            scene.as_os_str(),
        ],
    );
    run_porekit(
        &bin,
        &[
            "-q".as_ref(),
            "flow".as_ref(),
            scene.as_os_str(),
            "-o".as_ref(),
            flow.as_os_str(),
        ],
    );
    let wall = start.elapsed().as_secs_f64();
    let json_path = flow.join("flow.json");
    let text = std::fs::read_to_string(&json_path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", json_path.display()));
    let field = |key: &str| -> String {
        json_field(&text, key).unwrap_or_else(|| panic!("no {key:?} in {}", json_path.display()))
    };
    let k: f64 = field("permeability_m2").parse().unwrap();
    let l = n as f64 * VOXEL;
    Row {
        case,
        resolution: n,
        fluid: field("particles_fluid").parse().unwrap(),
        steps: field("steps").parse().unwrap(),
        wall,
        k_reduced: k / (l * l),
        reference,
        image: Some((c_image, reference * series(c_image) / series(c))),
        converged: field("converged") == "true",
    }
}

fn markdown(rows: &[Row]) -> String {
    let mut s = String::from(
        "| case | resolution | fluid particles | steps | wall (s) | k/L^2 | reference | error (%) | image c | error at image c (%) |\n\
         |---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        writeln!(
            s,
            "| {} | {} | {} | {} | {:.2} | {:.5e} | {:.5e} | {:+.3}{} | {} | {} |",
            r.case,
            r.resolution,
            r.fluid,
            r.steps,
            r.wall,
            r.k_reduced,
            r.reference,
            r.error_pct(),
            if r.converged { "" } else { " (not converged)" },
            r.image.map_or("-".into(), |(c, _)| format!("{c:.4}")),
            r.image_error_pct()
                .map_or("-".into(), |e| format!("{e:+.3}"))
        )
        .unwrap();
    }
    s
}

fn csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "case,resolution,fluid_particles,steps,wall_seconds,k_over_l2,reference,error_percent,converged,image_solid_fraction,reference_at_image_c,error_percent_at_image_c\n",
    );
    for r in rows {
        writeln!(
            s,
            "{},{},{},{},{:.4},{:.6e},{:.6e},{:.4},{},{},{},{}",
            r.case,
            r.resolution,
            r.fluid,
            r.steps,
            r.wall,
            r.k_reduced,
            r.reference,
            r.error_pct(),
            r.converged,
            r.image.map_or(String::new(), |(c, _)| format!("{c:.6}")),
            r.image.map_or(String::new(), |(_, k)| format!("{k:.6e}")),
            r.image_error_pct()
                .map_or(String::new(), |e| format!("{e:.4}"))
        )
        .unwrap();
    }
    s
}

/// |error| (%) against wall seconds on log axes, one line with markers per case.
fn plot(rows: &[Row]) -> Figure {
    let mut cases: Vec<&str> = Vec::new();
    for r in rows {
        if !cases.contains(&r.case) {
            cases.push(r.case);
        }
    }
    // |error| of exactly zero cannot sit on a log axis: floor it far below the others.
    let point = |r: &Row| (r.wall.max(1e-6), r.error_pct().abs().max(1e-6));
    let log_axis = |label: &str| Axis {
        label: label.into(),
        range: None,
        log: true,
    };
    Figure {
        title: "porekit: error against reference vs run time".into(),
        panels: vec![Panel {
            x: log_axis("wall time (s)"),
            y: log_axis("|error| (%)"),
            series: cases
                .iter()
                .map(|case| Series {
                    label: legend_name(case).into(),
                    points: rows.iter().filter(|r| r.case == *case).map(point).collect(),
                    style: Style::LineMarkers,
                })
                .collect(),
            ..Panel::default()
        }],
    }
}

fn legend_name(case: &str) -> &str {
    match case {
        "slit-2d" => "slit 2D",
        "cylinders-2d" => "cylinders 2D, c = 0.2",
        "spheres-3d" => "spheres SC 3D, c = 0.125",
        other => other,
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(out) = args.first().map(PathBuf::from) else {
        eprintln!("usage: convergence OUT [slit|cylinders|spheres ...]");
        std::process::exit(2);
    };
    let wanted = |case: &str| args.len() < 2 || args[1..].iter().any(|a| a == case);
    std::fs::create_dir_all(&out).unwrap();
    let work = out.join("work");
    let mut rows = Vec::new();
    let mut report = |r: Row| {
        eprintln!(
            "{} n = {}: k/L^2 = {:.5e} (ref {:.5e}), error {:+.3} %, {} fluid, {} steps, {:.2} s{}",
            r.case,
            r.resolution,
            r.k_reduced,
            r.reference,
            r.error_pct(),
            r.fluid,
            r.steps,
            r.wall,
            if r.converged { "" } else { ", NOT converged" }
        );
        rows.push(r);
    };
    if wanted("slit") {
        for n in SLIT_N {
            report(slit(n));
        }
    }
    if wanted("cylinders") {
        for n in CYL_N {
            report(array("cylinders-2d", 2, CYL_C, n, CYL_REF, &work));
        }
    }
    if wanted("spheres") {
        for n in SPH_N {
            report(array("spheres-3d", 3, SPH_C, n, SPH_REF, &work));
        }
    }
    std::fs::write(out.join("convergence.csv"), csv(&rows)).unwrap();
    write_figure(&plot(&rows), &out.join("convergence")).unwrap();
    print!("{}", markdown(&rows));
}
