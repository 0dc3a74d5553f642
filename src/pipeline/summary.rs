//! The one line of result each stage prints on stdout when it ends; logs and progress go to
//! stderr, so `porekit flow scene.h5 -o out > k.txt` keeps only the result.
//!
//! The line is comma-separated clauses, the headline first as `name = value unit`; numbers
//! are in Rust's `{:e}` form (`2.9464e-1`), which awk, Python and the shells' tools read.
//! The JSON files hold the full-precision values and every other key.

use serde_json::Value;

/// Significant digits after the point in the line's numbers in exponent form.
const DIGITS: usize = 4;

fn num(v: &Value) -> String {
    match v.as_f64() {
        Some(x) => format!("{x:.DIGITS$e}"),
        None => "null".into(),
    }
}

/// How a run ended: `interrupted`, `converged` or `not converged`.
fn status(result: &Value) -> &'static str {
    if result["interrupted"].as_bool() == Some(true) {
        "interrupted"
    } else if result["converged"].as_bool() == Some(true) {
        "converged"
    } else {
        "not converged"
    }
}

/// `k = 1.2340e-12 m^2 (1.2503e3 mD)`, or in reduced units `k = 2.9464e-1 length^2
/// (1.1786e0 spacing^2)`, from one run's keys of a described `flow.json`.
fn permeability(name: &str, run: &Value, units: &Value) -> String {
    let unit = units["permeability_m2"].as_str().unwrap_or("m^2");
    let second = match run.get("permeability_mD") {
        Some(md) => format!("{} mD", num(md)),
        None => format!("{} spacing^2", num(&run["permeability_reduced"])),
    };
    format!(
        "{name} = {} {unit} ({second})",
        num(&run["permeability_m2"])
    )
}

/// The line of `porekit flow` from its described `flow.json`: the permeability (per axis
/// `k_xx`, `k_yy`, ... with `--axis all`), how the run ended, and its iterations (steady) or
/// time steps (Lagrangian), summed over the axes.
pub fn flow_line(result: &Value) -> String {
    let units = &result["units"];
    let runs: Vec<&Value> = match result["runs"].as_array() {
        Some(runs) => runs.iter().collect(),
        None => vec![result],
    };
    let mut clauses: Vec<String> = runs
        .iter()
        .map(|r| match result["axis"].as_str() {
            Some("all") => {
                let a = r["axis"].as_str().unwrap_or("?");
                permeability(&format!("k_{a}{a}"), r, units)
            }
            _ => permeability("k", r, units),
        })
        .collect();
    clauses.push(status(result).into());
    let lagrangian = result["solver"].as_str() == Some("lagrangian");
    let count: u64 = runs
        .iter()
        .map(|r| {
            r[if lagrangian { "steps" } else { "iterations" }]
                .as_u64()
                .unwrap_or(0)
        })
        .sum();
    clauses.push(format!(
        "{count} {}",
        if lagrangian { "steps" } else { "iterations" }
    ));
    clauses.join(", ")
}

/// The line of `porekit mesh`: particle counts, porosity and the scene written.
pub fn mesh_line(fluid: usize, solid: usize, porosity: f64, scene: &std::path::Path) -> String {
    format!(
        "particles = {fluid} fluid + {solid} solid, porosity = {porosity:.4}, scene = {}",
        scene.display()
    )
}

/// The line of `porekit relperm` from its described `relperm.json`: for a displacement the
/// residual saturation of the displaced phase and the recovery factor, for steady state the
/// kr crossing; then how the run ended.
pub fn relperm_line(result: &Value) -> String {
    let fixed = |v: &Value| v.as_f64().map_or("null".into(), |x| format!("{x:.4}"));
    let mut clauses = Vec::new();
    if let Some(points) = result["points"].as_array() {
        clauses.push(match result["kr_crossing"].as_object() {
            Some(c) => format!(
                "kr crossing at S_w = {} (kr = {})",
                fixed(&c["saturation_wetting"]),
                fixed(&c["kr"])
            ),
            None => "kr curves do not cross".into(),
        });
        clauses.push(format!("{} saturation points", points.len()));
    } else {
        clauses.push(format!(
            "residual saturation = {} ({})",
            fixed(&result["residual_saturation"]),
            result["residual_phase"].as_str().unwrap_or("?")
        ));
        clauses.push(format!(
            "recovery factor = {}",
            fixed(&result["recovery_factor"])
        ));
    }
    clauses.push(status(result).into());
    clauses.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn flow_lines_in_si_reduced_and_for_the_tensor() {
        let si = json!({
            "permeability_m2": 1.234e-12, "permeability_mD": 1250.3, "permeability_reduced": 0.5,
            "converged": true, "interrupted": false, "solver": "steady", "iterations": 344,
            "units": {"permeability_m2": "m^2"},
        });
        assert_eq!(
            flow_line(&si),
            "k = 1.2340e-12 m^2 (1.2503e3 mD), converged, 344 iterations"
        );
        let reduced = json!({
            "permeability_m2": 0.29464, "permeability_reduced": 1.17856,
            "converged": false, "interrupted": false, "solver": "lagrangian", "steps": 3000,
            "units": {"permeability_m2": "length^2"},
        });
        assert_eq!(
            flow_line(&reduced),
            "k = 2.9464e-1 length^2 (1.1786e0 spacing^2), not converged, 3000 steps"
        );
        let run = |a: &str, k: f64| json!({"axis": a, "permeability_m2": k, "permeability_reduced": 4.0 * k, "iterations": 10});
        let tensor = json!({
            "axis": "all", "runs": [run("x", 1.0), run("y", 2.0)], "converged": true,
            "interrupted": true,
            "solver": "steady", "units": {"permeability_m2": "length^2"},
        });
        assert_eq!(
            flow_line(&tensor),
            "k_xx = 1.0000e0 length^2 (4.0000e0 spacing^2), k_yy = 2.0000e0 length^2 \
             (8.0000e0 spacing^2), interrupted, 20 iterations"
        );
    }

    #[test]
    fn relperm_lines() {
        let d = json!({
            "residual_saturation": 0.25, "residual_phase": "wetting", "recovery_factor": 0.75,
            "converged": true, "interrupted": false,
        });
        assert_eq!(
            relperm_line(&d),
            "residual saturation = 0.2500 (wetting), recovery factor = 0.7500, converged"
        );
        let s = json!({
            "points": [{}, {}, {}], "kr_crossing": {"saturation_wetting": 0.5, "kr": 0.125},
            "converged": false, "interrupted": false, "residual_saturation": null,
        });
        assert_eq!(
            relperm_line(&s),
            "kr crossing at S_w = 0.5000 (kr = 0.1250), 3 saturation points, not converged"
        );
        let s = json!({"points": [], "kr_crossing": null, "converged": true});
        assert_eq!(
            relperm_line(&s),
            "kr curves do not cross, 0 saturation points, converged"
        );
        assert_eq!(
            mesh_line(10, 5, 0.61234, std::path::Path::new("out/s.h5")),
            "particles = 10 fluid + 5 solid, porosity = 0.6123, scene = out/s.h5"
        );
    }
}
