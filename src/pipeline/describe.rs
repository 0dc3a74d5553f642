//! What every JSON output says about itself (`flow.json`, `relperm.json`, `info --json`):
//! `porekit_version`, `command` (argv), `input` (path and sha256) and `units`.
//!
//! Keys carry their unit in one suffix style (`_m2`, `_m_per_s`, `_pa`, `_s`, ...), so the
//! `units` map is read off the key names ([`unit_of_key`]); keys it does not list are
//! dimensionless or counts. The older names of a few contract keys are written beside the
//! new ones as deprecated aliases ([`DEPRECATED_ALIASES`]).

use anyhow::Context;
use serde_json::{Map, Value};
use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::Path;

/// Key suffixes and the unit each stands for; the longest match wins.
const UNIT_SUFFIXES: &[(&str, &str)] = &[
    ("_m2", "m^2"),
    ("_mD", "mD"),
    ("_m", "m"),
    ("_m_per_s", "m/s"),
    ("_m_per_s2", "m/s^2"),
    ("_per_s", "1/s"),
    ("_s", "s"),
    ("_pa", "Pa"),
    ("_pa_s", "Pa s"),
    ("_kg_per_m3", "kg/m^3"),
    ("_kg_per_m2", "kg/m^2"),
    ("_n_per_m", "N/m"),
    ("_deg", "deg"),
    ("_reduced", "spacing^2"),
];

/// `(old name, new name)`: the old keys are still written, with the new key's value.
/// Deprecated: scripts should read the new names.
pub const DEPRECATED_ALIASES: &[(&str, &str)] = &[
    ("darcy_velocity", "darcy_velocity_m_per_s"),
    ("mean_pore_velocity", "mean_pore_velocity_m_per_s"),
    ("simulated_time", "simulated_time_s"),
    ("wall_seconds", "wall_s"),
    ("particle_steps_per_second", "particle_steps_per_s"),
    ("breakthrough_time", "breakthrough_time_s"),
];

/// The unit a key's suffix names, if any.
pub fn unit_of_key(key: &str) -> Option<&'static str> {
    UNIT_SUFFIXES
        .iter()
        .filter(|(suffix, _)| key.ends_with(suffix) && key.len() > suffix.len())
        .max_by_key(|(suffix, _)| suffix.len())
        .map(|(_, unit)| *unit)
        .or_else(|| {
            DEPRECATED_ALIASES
                .iter()
                .find(|(old, _)| *old == key)
                .and_then(|(_, new)| unit_of_key(new))
        })
}

/// Key of a mass density in `dim` dimensions (kg/m^3, or kg/m^2 for a 2D scene).
pub fn mass_density_key(prefix: &str, dim: usize) -> String {
    format!("{prefix}_kg_per_m{dim}")
}

/// SHA-256 of a file, as lowercase hex.
pub fn sha256_file(path: &Path) -> anyhow::Result<String> {
    let mut file = std::fs::File::open(path)
        .with_context(|| format!("cannot read {} to hash it", path.display()))?;
    let mut hasher = Sha256::new();
    let mut buffer = vec![0u8; 1 << 20];
    loop {
        let n = file
            .read(&mut buffer)
            .with_context(|| format!("cannot read {} to hash it", path.display()))?;
        if n == 0 {
            break;
        }
        hasher.update(&buffer[..n]);
    }
    Ok(hasher
        .finalize()
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect())
}

/// `result` (a JSON object) with the deprecated aliases added at every level, then
/// `porekit_version`, `command`, `input` {path, sha256 of `input`} and `units` (every key
/// with a unit suffix, at any depth).
pub fn describe(result: Value, input: &Path) -> anyhow::Result<Value> {
    let mut result = result;
    add_aliases(&mut result);
    let mut units = Map::new();
    collect_units(&result, &mut units);
    let Value::Object(mut map) = result else {
        anyhow::bail!("a JSON result must be an object");
    };
    map.insert(
        "porekit_version".into(),
        Value::from(env!("CARGO_PKG_VERSION")),
    );
    map.insert(
        "command".into(),
        Value::from(std::env::args().collect::<Vec<_>>()),
    );
    map.insert(
        "input".into(),
        serde_json::json!({
            "path": input.display().to_string(),
            "sha256": sha256_file(input)?,
        }),
    );
    map.insert("units".into(), Value::Object(units));
    Ok(Value::Object(map))
}

fn add_aliases(value: &mut Value) {
    match value {
        Value::Object(map) => {
            for v in map.values_mut() {
                add_aliases(v);
            }
            for (old, new) in DEPRECATED_ALIASES {
                if let Some(v) = map.get(*new).cloned() {
                    map.insert(old.to_string(), v);
                }
            }
        }
        Value::Array(list) => list.iter_mut().for_each(add_aliases),
        _ => {}
    }
}

fn collect_units(value: &Value, units: &mut Map<String, Value>) {
    match value {
        Value::Object(map) => {
            for (k, v) in map {
                if let Some(unit) = unit_of_key(k) {
                    units.insert(k.clone(), Value::from(unit));
                }
                collect_units(v, units);
            }
        }
        Value::Array(list) => list.iter().for_each(|v| collect_units(v, units)),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_come_from_the_suffix() {
        assert_eq!(unit_of_key("permeability_m2"), Some("m^2"));
        assert_eq!(unit_of_key("darcy_velocity_m_per_s"), Some("m/s"));
        assert_eq!(unit_of_key("body_acceleration_m_per_s2"), Some("m/s^2"));
        assert_eq!(unit_of_key("viscosity_pa_s"), Some("Pa s"));
        assert_eq!(unit_of_key("background_pressure_pa"), Some("Pa"));
        assert_eq!(unit_of_key("particle_steps_per_s"), Some("1/s"));
        assert_eq!(unit_of_key("wall_s"), Some("s"));
        assert_eq!(unit_of_key("wall_seconds"), Some("s"));
        assert_eq!(unit_of_key("permeability_mD"), Some("mD"));
        assert_eq!(unit_of_key("porosity"), None);
        assert_eq!(unit_of_key("steps"), None);
        assert_eq!(mass_density_key("density", 3), "density_kg_per_m3");
    }

    #[test]
    fn describe_adds_provenance_units_and_aliases() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("in.h5");
        std::fs::write(&input, b"abc").unwrap();
        let v = serde_json::json!({
            "wall_s": 2.0,
            "runs": [{"darcy_velocity_m_per_s": [1.0, 0.0], "porosity": 0.3}],
        });
        let d = describe(v, &input).unwrap();
        assert_eq!(
            d["input"]["sha256"],
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(d["porekit_version"], env!("CARGO_PKG_VERSION"));
        assert!(d["command"].is_array());
        assert_eq!(d["wall_seconds"], 2.0);
        assert_eq!(
            d["runs"][0]["darcy_velocity"],
            serde_json::json!([1.0, 0.0])
        );
        assert_eq!(d["units"]["darcy_velocity_m_per_s"], "m/s");
        assert_eq!(d["units"]["wall_seconds"], "s");
        assert!(d["units"].get("porosity").is_none());
        let msg = describe(serde_json::json!({}), &dir.path().join("gone.h5"))
            .unwrap_err()
            .to_string();
        assert!(msg.contains("gone.h5"), "{msg}");
    }
}
