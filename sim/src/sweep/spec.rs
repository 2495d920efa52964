//! The sweep file (`config/sweep.toml`, docs/robustness.md) and its expansion into cases.
//!
//! A sweep names parameters — a key of the run configuration and the values it takes — and
//! either varies them one at a time around the base configuration (`mode = "one-at-a-time"`,
//! the default) or runs every combination (`mode = "product"`); `[[case]]` tables add listed
//! cases. Every case is the base configuration with some keys set, validated as a config file
//! is; cases whose configuration equals an earlier one's are run once.

use std::path::{Path, PathBuf};

use adrc_common::config::{Config, ConfigError, Law};
use serde::Deserialize;

/// Why a sweep file cannot be run.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// The file could not be read.
    #[error("cannot read sweep file {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid TOML for the sweep schema.
    #[error("invalid sweep file {}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message (it names the key and the line).
        message: String,
    },
    /// A parameter or case of the file cannot be applied.
    #[error("invalid sweep: {0}")]
    Invalid(String),
    /// A case's configuration is refused.
    #[error("sweep case `{case}`: {source}")]
    Config {
        /// The case.
        case: String,
        /// The refusal.
        #[source]
        source: ConfigError,
    },
}

/// How the parameters combine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// Each parameter through its values, every other at the base configuration's value.
    #[default]
    OneAtATime,
    /// Every combination of the parameters' values (the cartesian product).
    Product,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default)]
    mode: Mode,
    #[serde(default = "both_laws")]
    laws: Vec<Law>,
    seed: Option<u64>,
    #[serde(default)]
    parameter: Vec<ParameterSpec>,
    #[serde(default)]
    case: Vec<CaseSpec>,
}

fn both_laws() -> Vec<Law> {
    vec![Law::Adrc, Law::QuaternionPd]
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ParameterSpec {
    name: String,
    key: String,
    values: Vec<toml::Value>,
    label: Option<String>,
    display_scale: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CaseSpec {
    name: String,
    set: toml::Table,
}

/// One varied parameter.
#[derive(Debug, Clone, PartialEq)]
pub struct Parameter {
    /// Short name, used in case names (`delta_all`).
    pub name: String,
    /// The dotted config key (`robustness.inertia_error`, `robustness.inertia_error[0]`).
    pub key: String,
    /// Axis label of its figure.
    pub label: String,
    /// Factor from the value to the figure's axis (100 for a fraction shown in %).
    pub display_scale: f64,
    /// (value, index of the case that runs it) for each of its values: in one-at-a-time mode
    /// one case per value (the base value's is the nominal case); in a product every case.
    pub points: Vec<(f64, usize)>,
}

/// One configuration of the sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// `nominal`, `name=value` (one at a time), `a=x b=y` (product), or a listed case's name.
    pub name: String,
    /// The resolved, validated configuration.
    pub config: Config,
}

/// An expanded sweep: the laws, the parameters and the distinct cases, in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// How the parameters combine.
    pub mode: Mode,
    /// Every case runs with each of these laws.
    pub laws: Vec<Law>,
    /// The varied parameters.
    pub parameters: Vec<Parameter>,
    /// The distinct cases.
    pub cases: Vec<Case>,
}

impl Sweep {
    /// Reads a sweep file and expands it over `base`.
    ///
    /// # Errors
    /// [`SweepError`].
    pub fn load(path: &Path, base: &Config) -> Result<Sweep, SweepError> {
        let text = std::fs::read_to_string(path).map_err(|source| SweepError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Sweep::from_toml_str(&text, base).map_err(|e| match e {
            SweepError::Parse { message, .. } => SweepError::Parse {
                path: path.to_path_buf(),
                message,
            },
            other => other,
        })
    }

    /// Parses sweep TOML and expands it over `base`.
    ///
    /// # Errors
    /// [`SweepError`].
    pub fn from_toml_str(text: &str, base: &Config) -> Result<Sweep, SweepError> {
        let file: File = toml::from_str(text).map_err(|e| SweepError::Parse {
            path: PathBuf::from("<string>"),
            message: e.to_string(),
        })?;
        expand(file, base)
    }

    /// Runs in all: cases × laws.
    #[must_use]
    pub fn runs(&self) -> usize {
        self.cases.len() * self.laws.len()
    }
}

fn invalid(message: String) -> SweepError {
    SweepError::Invalid(message)
}

fn expand(file: File, base: &Config) -> Result<Sweep, SweepError> {
    if file.laws.is_empty() {
        return Err(invalid("`laws` is empty".into()));
    }
    let mut base_table: toml::Table =
        toml::from_str(&base.to_toml_string()).expect("a config's TOML parses back");
    if let Some(seed) = file.seed {
        let seed = i64::try_from(seed)
            .map_err(|_| invalid(format!("`seed` must fit TOML's integers (got {seed})")))?;
        set_value(
            &mut base_table,
            "robustness.noise_seed",
            &toml::Value::Integer(seed),
        )?;
    }
    let mut parameters = Vec::new();
    let mut values = Vec::new();
    for p in &file.parameter {
        if p.values.is_empty() {
            return Err(invalid(format!("parameter `{}` has no values", p.name)));
        }
        if parameters.iter().any(|q: &Parameter| q.name == p.name) {
            return Err(invalid(format!("two parameters are named `{}`", p.name)));
        }
        let scale = p.display_scale.unwrap_or(1.0);
        if !(scale.is_finite() && scale != 0.0) {
            return Err(invalid(format!(
                "parameter `{}`: display_scale must be finite and non-zero (got {scale})",
                p.name
            )));
        }
        let vs = p
            .values
            .iter()
            .map(|v| {
                number(v).ok_or_else(|| {
                    invalid(format!("parameter `{}`: value {v} is not a number", p.name))
                })
            })
            .collect::<Result<Vec<f64>, _>>()?;
        // Checked once here, so that a wrong key is named before any case is built.
        set_number(&mut base_table.clone(), &p.key, vs[0])
            .map_err(|e| invalid(format!("parameter `{}`: {e}", p.name)))?;
        parameters.push(Parameter {
            name: p.name.clone(),
            key: p.key.clone(),
            label: p.label.clone().unwrap_or_else(|| p.key.clone()),
            display_scale: scale,
            points: Vec::new(),
        });
        values.push(vs);
    }

    let mut cases: Vec<Case> = Vec::new();
    // The index of the case with `config`, adding it under `name` if it is new.
    let mut add = |name: String, table: &toml::Table| -> Result<usize, SweepError> {
        let config = Config::from_toml_str(&toml::to_string(table).expect("a table serialises"))
            .map_err(|source| SweepError::Config {
                case: name.clone(),
                source,
            })?;
        if let Some(i) = cases.iter().position(|c| c.config == config) {
            return Ok(i);
        }
        cases.push(Case { name, config });
        Ok(cases.len() - 1)
    };
    match file.mode {
        Mode::OneAtATime => {
            add("nominal".into(), &base_table)?;
            for (p, vs) in parameters.iter_mut().zip(&values) {
                for &v in vs {
                    let mut table = base_table.clone();
                    set_number(&mut table, &p.key, v).map_err(invalid)?;
                    let i = add(format!("{}={v}", p.name), &table)?;
                    p.points.push((v, i));
                }
            }
        }
        Mode::Product => {
            if parameters.is_empty() {
                add("nominal".into(), &base_table)?;
            }
            let total: usize = values.iter().map(Vec::len).product();
            let mut pick = vec![0usize; values.len()];
            for _ in 0..(if parameters.is_empty() { 0 } else { total }) {
                let mut table = base_table.clone();
                let mut name = Vec::new();
                for (j, p) in parameters.iter().enumerate() {
                    let v = values[j][pick[j]];
                    set_number(&mut table, &p.key, v).map_err(invalid)?;
                    name.push(format!("{}={v}", p.name));
                }
                let i = add(name.join(" "), &table)?;
                for (j, p) in parameters.iter_mut().enumerate() {
                    p.points.push((values[j][pick[j]], i));
                }
                // The next combination, the last parameter fastest.
                for j in (0..pick.len()).rev() {
                    pick[j] += 1;
                    if pick[j] < values[j].len() {
                        break;
                    }
                    pick[j] = 0;
                }
            }
        }
    }
    for c in &file.case {
        if c.name.trim().is_empty() {
            return Err(invalid("a [[case]] has an empty name".into()));
        }
        let mut table = base_table.clone();
        for (key, v) in &c.set {
            let x = number(v).ok_or_else(|| {
                invalid(format!("case `{}`: `{key}` = {v} is not a number", c.name))
            })?;
            set_number(&mut table, key, x)
                .map_err(|e| invalid(format!("case `{}`: {e}", c.name)))?;
        }
        add(c.name.clone(), &table)?;
    }
    let mut names: Vec<&str> = cases.iter().map(|c| c.name.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        return Err(invalid(format!("two cases are named `{}`", w[0])));
    }
    Ok(Sweep {
        mode: file.mode,
        laws: file.laws,
        parameters,
        cases,
    })
}

/// A TOML number as f64.
fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(f) => Some(*f),
        _ => None,
    }
}

/// `value` as a TOML value of the kind `like` is (an integer key takes whole numbers only).
fn typed(like: &toml::Value, value: f64, key: &str) -> Result<toml::Value, String> {
    match like {
        toml::Value::Float(_) => Ok(toml::Value::Float(value)),
        toml::Value::Integer(_) => {
            if value.fract() == 0.0 && value.abs() < 9.0e18 {
                Ok(toml::Value::Integer(value as i64))
            } else {
                Err(format!("`{key}` takes whole numbers (got {value})"))
            }
        }
        other => Err(format!("`{key}` is not a number ({})", other.type_str())),
    }
}

/// Sets the number at `key` (`section.key`, `section.key[i]`; a plain array key gets `value`
/// in every element).
fn set_number(table: &mut toml::Table, key: &str, value: f64) -> Result<(), String> {
    let (path, index) = split_index(key)?;
    let slot = slot(table, path)?;
    match (slot, index) {
        (toml::Value::Array(items), Some(i)) => {
            let len = items.len();
            let item = items.get_mut(i).ok_or_else(|| {
                format!("`{key}`: index {i} is out of range (the array has {len})")
            })?;
            *item = typed(item, value, key)?;
        }
        (toml::Value::Array(items), None) => {
            for item in items.iter_mut() {
                *item = typed(item, value, key)?;
            }
        }
        (_, Some(_)) => return Err(format!("`{path}` is not an array")),
        (slot, None) => *slot = typed(slot, value, key)?,
    }
    Ok(())
}

fn set_value(table: &mut toml::Table, key: &str, value: &toml::Value) -> Result<(), SweepError> {
    let slot = slot(table, key).map_err(invalid)?;
    *slot = value.clone();
    Ok(())
}

fn split_index(key: &str) -> Result<(&str, Option<usize>), String> {
    match key.split_once('[') {
        None => Ok((key, None)),
        Some((path, rest)) => {
            let i = rest
                .strip_suffix(']')
                .and_then(|n| n.parse().ok())
                .ok_or_else(|| format!("`{key}`: expected `key[index]`"))?;
            Ok((path, Some(i)))
        }
    }
}

/// The value at a dotted path of the resolved configuration's table.
fn slot<'a>(table: &'a mut toml::Table, path: &str) -> Result<&'a mut toml::Value, String> {
    let missing = || format!("`{path}` is not a key of the configuration (docs/configuration.md)");
    let (sections, key) = match path.rsplit_once('.') {
        Some((s, k)) => (Some(s), k),
        None => (None, path),
    };
    let mut t = table;
    if let Some(sections) = sections {
        for s in sections.split('.') {
            t = t
                .get_mut(s)
                .and_then(toml::Value::as_table_mut)
                .ok_or_else(missing)?;
        }
    }
    match t.get_mut(key) {
        Some(v) if !v.is_table() => Ok(v),
        _ => Err(missing()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO: &str = r#"
        seed = 3
        [[parameter]]
        name = "delta_all"
        key = "robustness.inertia_error"
        values = [-0.3, 0.0, 0.3]
        display_scale = 100.0
        [[parameter]]
        name = "d"
        key = "robustness.measurement_delay_ticks"
        values = [0, 2]
    "#;

    #[test]
    fn one_at_a_time_runs_the_nominal_once_and_each_other_value() {
        let s = Sweep::from_toml_str(TWO, &Config::default()).unwrap();
        let names: Vec<&str> = s.cases.iter().map(|c| c.name.as_str()).collect();
        assert_eq!(names, ["nominal", "delta_all=-0.3", "delta_all=0.3", "d=2"]);
        assert_eq!(s.laws, [Law::Adrc, Law::QuaternionPd]);
        assert_eq!(s.runs(), 8);
        assert_eq!(s.parameters[0].points, [(-0.3, 1), (0.0, 0), (0.3, 2)]);
        assert_eq!(s.parameters[1].points, [(0.0, 0), (2.0, 3)]);
        assert_eq!(s.cases[1].config.robustness.inertia_error, [-0.3; 3]);
        assert_eq!(s.cases[3].config.robustness.measurement_delay_ticks, 2);
        assert!(s.cases.iter().all(|c| c.config.robustness.noise_seed == 3));
        // The nominal case is the base configuration but for the seed.
        let mut nominal = s.cases[0].config.clone();
        nominal.robustness.noise_seed = 0;
        assert_eq!(nominal, Config::default());
    }

    #[test]
    fn a_product_runs_every_combination_and_listed_cases_follow() {
        let text = format!(
            "mode = \"product\"\nlaws = [\"adrc\"]\n{TWO}\n[[case]]\nname = \"slow\"\n\
             set = {{ \"observer.bandwidth_rad_s\" = 50, \"robustness.inertia_error[2]\" = 0.1 }}\n"
        );
        let s = Sweep::from_toml_str(&text, &Config::default()).unwrap();
        assert_eq!(s.cases.len(), 7);
        assert_eq!(s.cases[0].name, "delta_all=-0.3 d=0");
        assert_eq!(s.cases[5].name, "delta_all=0.3 d=2");
        let slow = &s.cases[6].config;
        assert_eq!(slow.observer.bandwidth_rad_s, 50.0);
        assert_eq!(slow.robustness.inertia_error, [0.0, 0.0, 0.1]);
        assert_eq!(s.parameters[1].points.len(), 6);
    }

    #[test]
    fn wrong_keys_values_and_refused_configs_are_named() {
        let err = |text: &str| {
            Sweep::from_toml_str(text, &Config::default())
                .unwrap_err()
                .to_string()
        };
        let e = err("[[parameter]]\nname = \"x\"\nkey = \"robustness.nope\"\nvalues = [1.0]");
        assert!(e.contains("`robustness.nope` is not a key"), "{e}");
        let e = err("[[parameter]]\nname = \"x\"\nkey = \"robustness.measurement_delay_ticks\"\nvalues = [0.5]");
        assert!(e.contains("takes whole numbers (got 0.5)"), "{e}");
        let e = err(
            "[[parameter]]\nname = \"x\"\nkey = \"robustness.inertia_error[3]\"\nvalues = [0.1]",
        );
        assert!(e.contains("index 3 is out of range"), "{e}");
        let e = err("[[parameter]]\nname = \"x\"\nkey = \"robustness.actuator_bound_scale\"\nvalues = [1.0, 1.5]");
        assert!(e.contains("sweep case `x=1.5`"), "{e}");
        assert!(
            e.contains("`robustness.actuator_bound_scale` must be in (0, 1]"),
            "{e}"
        );
        let e = err("laws = []");
        assert!(e.contains("`laws` is empty"), "{e}");
        let e = err("[[parameter]]\nname = \"x\"\nkey = \"controller.law\"\nvalues = [1]");
        assert!(e.contains("is not a number"), "{e}");
        let e = err("sed = 1");
        assert!(e.contains("unknown field `sed`"), "{e}");
    }
}
