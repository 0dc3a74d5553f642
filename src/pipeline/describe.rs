//! What every JSON output says about itself (`flow.json`, `relperm.json`, `info --json`):
//! `porekit_version`, `command` (argv), `input` (path and sha256) and `units`.
//!
//! Keys carry their unit in one suffix style (`_m2`, `_m_per_s`, `_pa`, `_s`, ...), so the
//! `units` map is read off the key names ([`unit_of_key`]); keys it does not list are
//! dimensionless or counts. The older names of a few contract keys are written beside the
//! new ones as deprecated aliases ([`DEPRECATED_ALIASES`]).
//!
//! The key names are the same in both unit systems, so scripts read one name; the suffix
//! names the SI unit, and `length_unit` with the `units` map say what the numbers are in: a
//! reduced run maps each SI unit to its reduced counterpart (`m^2` -> `length^2`, simulated
//! `s` -> `time`; wall-clock seconds stay `s`) and leaves out the keys in SI-only units
//! (`_mD`), which have no meaning there.

use crate::units::{Units, LENGTH_UNIT_KEY};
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

/// Keys in wall-clock seconds (or per wall-clock second): `s` in every unit system.
const WALL_CLOCK_KEYS: &[&str] = &[
    "wall_s",
    "wall_seconds",
    "setup_s",
    "step_wall_s",
    "particle_steps_per_s",
    "particle_steps_per_second",
    "particle_iterations_per_s",
];

/// The unit of `key` in `system` units: the suffix's, mapped to reduced units in a reduced
/// run except for wall-clock keys; `Some(None)` for a key in a unit the system lacks (mD in
/// reduced units), `None` for a key without a unit.
fn unit_in(key: &str, system: Units) -> Option<Option<String>> {
    let si = unit_of_key(key)?;
    if WALL_CLOCK_KEYS.contains(&key) {
        return Some(Some(si.to_string()));
    }
    Some(system.try_label(si).map(|l| l.into_owned()))
}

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
/// `porekit_version`, `command`, `input` {path, sha256 of `input`}, `length_unit` (`m` or
/// `reduced`) and `units` (every key with a unit suffix, at any depth, in `system` units).
/// In reduced units the keys in SI-only units are removed first.
pub fn describe(result: Value, input: &Path, system: Units) -> anyhow::Result<Value> {
    let mut result = result;
    add_aliases(&mut result);
    drop_keys_without_unit(&mut result, system);
    let mut units = Map::new();
    collect_units(&result, system, &mut units);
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
    map.insert(LENGTH_UNIT_KEY.into(), Value::from(system.name()));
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

/// Remove, at every depth, the keys whose unit `system` does not have.
fn drop_keys_without_unit(value: &mut Value, system: Units) {
    match value {
        Value::Object(map) => {
            map.retain(|k, _| !matches!(unit_in(k, system), Some(None)));
            map.values_mut()
                .for_each(|v| drop_keys_without_unit(v, system));
        }
        Value::Array(list) => list
            .iter_mut()
            .for_each(|v| drop_keys_without_unit(v, system)),
        _ => {}
    }
}

fn collect_units(value: &Value, system: Units, units: &mut Map<String, Value>) {
    match value {
        Value::Object(map) => {
            for (k, v) in map {
                if let Some(Some(unit)) = unit_in(k, system) {
                    units.insert(k.clone(), Value::from(unit));
                }
                collect_units(v, system, units);
            }
        }
        Value::Array(list) => list.iter().for_each(|v| collect_units(v, system, units)),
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
        let d = describe(v, &input, Units::Si).unwrap();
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
        assert_eq!(d["length_unit"], "m");
        let msg = describe(
            serde_json::json!({}),
            &dir.path().join("gone.h5"),
            Units::Si,
        )
        .unwrap_err()
        .to_string();
        assert!(msg.contains("gone.h5"), "{msg}");
    }

    #[test]
    fn reduced_units_keep_the_keys_relabel_the_units_and_drop_millidarcy() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("in.h5");
        std::fs::write(&input, b"abc").unwrap();
        let v = serde_json::json!({
            "permeability_m2": 0.25,
            "permeability_mD": 2.5e14,
            "permeability_reduced": 1.0,
            "simulated_time_s": 3.0,
            "wall_s": 2.0,
            "particle_steps_per_s": 1e6,
            "runs": [{"darcy_velocity_m_per_s": [1.0, 0.0], "permeability_tensor_mD": [1.0]}],
        });
        let d = describe(v.clone(), &input, Units::Reduced).unwrap();
        assert_eq!(d["length_unit"], "reduced");
        assert_eq!(d["permeability_m2"], 0.25);
        assert!(d.get("permeability_mD").is_none(), "{d:#}");
        assert!(
            d["runs"][0].get("permeability_tensor_mD").is_none(),
            "{d:#}"
        );
        let u = &d["units"];
        assert_eq!(u["permeability_m2"], "length^2");
        assert_eq!(u["permeability_reduced"], "spacing^2");
        assert_eq!(u["simulated_time_s"], "time");
        assert_eq!(u["simulated_time"], "time");
        assert_eq!(u["darcy_velocity_m_per_s"], "length/time");
        assert_eq!(u["wall_s"], "s");
        assert_eq!(u["particle_steps_per_s"], "1/s");
        assert!(u.get("permeability_mD").is_none());
        // The same result in SI keeps millidarcy.
        let d = describe(v, &input, Units::Si).unwrap();
        assert_eq!(d["units"]["permeability_mD"], "mD");
        assert_eq!(d["units"]["simulated_time_s"], "s");
    }
}
