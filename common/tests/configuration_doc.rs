//! docs/configuration.md against the code: every key of [`Config`] is documented, the document
//! lists no key the config does not have, and every documented default is the one
//! `Config::default()` has.
//!
//! The code's side: the keys and defaults of `Config::default().to_toml_string()`, parsed with
//! the `toml` crate and walked into `section.key` paths (`runtime.plant.wait`), each default in
//! the text the serialiser prints for it. A key whose default is `None` (e.g.
//! `fifo_priority`) is absent from that text; such keys are found by asking the parser itself:
//! an unknown key in a section makes it list every key that section accepts (the config
//! denies unknown fields).
//!
//! The document's side (its format is described at its top): a heading ``## `[section]` ``
//! starts the table of that section; in each table row the first column is the key in
//! backticks and the second its default in backticks, or `—` for a key absent from the default
//! configuration.

use std::collections::{BTreeMap, BTreeSet};

use adrc_common::config::Config;

const DOC: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/configuration.md");

/// A documented default: a TOML value as printed, or absent from the default configuration.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Documented {
    Value(String),
    Absent,
}

impl std::fmt::Display for Documented {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Documented::Value(v) => write!(f, "`{v}`"),
            Documented::Absent => f.write_str("— (absent from the default config)"),
        }
    }
}

/// What the code has: each section's path, and each key's default.
struct Code {
    sections: BTreeSet<String>,
    keys: BTreeMap<String, Documented>,
}

/// Walks a TOML table into `prefix.key` leaves and the paths of its sub-tables.
fn walk(table: &toml::Table, prefix: &str, code: &mut Code) {
    for (key, value) in table {
        let path = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        match value {
            toml::Value::Table(sub) => {
                code.sections.insert(path.clone());
                walk(sub, &path, code);
            }
            leaf => {
                code.keys.insert(path, Documented::Value(leaf.to_string()));
            }
        }
    }
}

/// Every key the parser accepts in `section` (`""`: the top level), from its message for an
/// unknown key: "unknown field `x`, expected one of `a`, `b`" (or "expected `a` or `b`").
fn accepted_keys(section: &str) -> BTreeSet<String> {
    let header = if section.is_empty() {
        String::new()
    } else {
        format!("[{section}]\n")
    };
    let probe = "not_a_key_of_any_section";
    let err = Config::from_toml_str(&format!("{header}{probe} = 0\n"))
        .expect_err("an unknown key must be refused")
        .to_string();
    let expected = err
        .split_once(&format!("unknown field `{probe}`, expected"))
        .unwrap_or_else(|| panic!("the parser's message for an unknown key changed: {err}"))
        .1;
    let names: BTreeSet<String> = expected
        .lines()
        .next()
        .unwrap_or("")
        .split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect();
    assert!(
        !names.is_empty(),
        "no key names in the parser's message: {err}"
    );
    names
}

fn code() -> Code {
    let text = Config::default().to_toml_string();
    let table: toml::Table = toml::from_str(&text).expect("the default config parses back");
    let mut code = Code {
        sections: BTreeSet::new(),
        keys: BTreeMap::new(),
    };
    walk(&table, "", &mut code);
    // Keys without a default (Option fields that are None) are not in the text.
    let top = accepted_keys("");
    for name in &top {
        assert!(
            code.sections.contains(name),
            "section [{name}] is accepted by the parser but absent from the default config: \
             this test would not see its keys"
        );
    }
    for section in code.sections.clone() {
        for name in accepted_keys(&section) {
            let path = format!("{section}.{name}");
            if !code.sections.contains(&path) {
                code.keys.entry(path).or_insert(Documented::Absent);
            }
        }
    }
    code
}

/// Splits a table row into its cells, honouring `\|` inside a cell.
fn cells(row: &str) -> Vec<String> {
    let inner = row.trim().trim_start_matches('|').trim_end_matches('|');
    let mut out = vec![String::new()];
    let mut chars = inner.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '\\' if chars.peek() == Some(&'|') => {
                out.last_mut().unwrap().push('|');
                chars.next();
            }
            '|' => out.push(String::new()),
            c => out.last_mut().unwrap().push(c),
        }
    }
    out.iter().map(|c| c.trim().to_string()).collect()
}

/// The text between one pair of backticks, if the cell is exactly that.
fn code_span(cell: &str) -> Option<&str> {
    cell.strip_prefix('`')?
        .strip_suffix('`')
        .filter(|s| !s.contains('`'))
}

/// The documented keys (`section.key` → default, line number), or the problems with the
/// document's format.
fn documented(text: &str) -> Result<BTreeMap<String, (Documented, usize)>, Vec<String>> {
    let mut keys = BTreeMap::new();
    let mut problems = Vec::new();
    let mut section: Option<String> = None;
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        if let Some(heading) = line.strip_prefix("## ") {
            section = code_span(heading.trim())
                .and_then(|s| s.strip_prefix('['))
                .and_then(|s| s.strip_suffix(']'))
                .map(str::to_string);
            continue;
        }
        if line.starts_with('#') {
            section = None;
            continue;
        }
        if !line.trim_start().starts_with('|') {
            continue;
        }
        let row = cells(line);
        if row[0] == "key" || row[0].starts_with("---") {
            continue; // the header row and the separator
        }
        let Some(section) = &section else {
            problems.push(format!(
                "line {n}: a table row outside a ``## `[section]` `` heading: {line}"
            ));
            continue;
        };
        let Some(key) = code_span(&row[0]) else {
            problems.push(format!(
                "line {n}: the first column must be the key in backticks: {line}"
            ));
            continue;
        };
        let default = match row.get(1).map(String::as_str) {
            Some("—") => Documented::Absent,
            Some(cell) => match code_span(cell) {
                Some(v) => Documented::Value(v.to_string()),
                None => {
                    problems.push(format!(
                        "line {n}: the second column must be the default in backticks, or — \
                         when the key is absent from the default config: {line}"
                    ));
                    continue;
                }
            },
            None => {
                problems.push(format!("line {n}: no default column: {line}"));
                continue;
            }
        };
        let path = format!("{section}.{key}");
        if let Some((_, first)) = keys.insert(path.clone(), (default, n)) {
            problems.push(format!(
                "line {n}: `{path}` is documented twice (first on line {first})"
            ));
        }
    }
    if problems.is_empty() {
        Ok(keys)
    } else {
        Err(problems)
    }
}

/// What is wrong with the document, one sentence each.
fn mismatches(code: &Code, doc: &BTreeMap<String, (Documented, usize)>) -> Vec<String> {
    let mut out = Vec::new();
    for (path, default) in &code.keys {
        if !doc.contains_key(path) {
            let (section, key) = path.rsplit_once('.').unwrap();
            out.push(format!(
                "`{path}` is missing: add a row `{key}` with default {default} to the table \
                 under ## `[{section}]`"
            ));
        }
    }
    for (path, (default, line)) in doc {
        match code.keys.get(path) {
            None => out.push(format!(
                "line {line}: `{path}` is documented, but Config has no such key"
            )),
            Some(actual) if actual != default => out.push(format!(
                "line {line}: `{path}` is documented with default {default}, but \
                 Config::default() has {actual}"
            )),
            Some(_) => {}
        }
    }
    out
}

#[test]
fn configuration_doc_lists_every_key_with_its_default() {
    let text = std::fs::read_to_string(DOC).unwrap_or_else(|e| panic!("cannot read {DOC}: {e}"));
    let doc = documented(&text).unwrap_or_else(|problems| {
        panic!(
            "docs/configuration.md is not in the format this test reads:\n  {}",
            problems.join("\n  ")
        )
    });
    let code = code();
    let wrong = mismatches(&code, &doc);
    assert!(
        wrong.is_empty(),
        "docs/configuration.md does not match common/src/config.rs ({} keys in the code, {} \
         documented):\n  {}",
        code.keys.len(),
        doc.len(),
        wrong.join("\n  ")
    );
}

/// The checks themselves: a missing row, an extra row and a wrong default are each reported.
#[test]
fn a_missing_key_an_extra_key_and_a_wrong_default_are_reported() {
    let code = Code {
        sections: BTreeSet::from(["scenario".to_string()]),
        keys: BTreeMap::from([
            (
                "scenario.horizon_s".to_string(),
                Documented::Value("10.0".into()),
            ),
            (
                "scenario.period_s".to_string(),
                Documented::Value("0.001".into()),
            ),
            ("scenario.q0".to_string(), Documented::Absent),
        ]),
    };
    let doc = documented(
        "## `[scenario]`\n\n| key | default |\n|---|---|\n| `horizon_s` | `20.0` |\n\
         | `period_s` | `0.001` |\n| `horizon` | `1.0` |\n",
    )
    .unwrap();
    let wrong = mismatches(&code, &doc);
    assert_eq!(wrong.len(), 3, "{wrong:#?}");
    assert!(
        wrong[0].contains("`scenario.q0` is missing"),
        "{}",
        wrong[0]
    );
    assert!(
        wrong[1].contains("`scenario.horizon` is documented, but Config has no such key"),
        "{}",
        wrong[1]
    );
    assert!(
        wrong[2].contains("`scenario.horizon_s` is documented with default `20.0`"),
        "{}",
        wrong[2]
    );
}

#[test]
fn cells_keep_escaped_pipes() {
    assert_eq!(
        cells("| `m2_nm` | `[1.0]` | \\|Γ_i\\| ≤ M_i2 |"),
        ["`m2_nm`", "`[1.0]`", "|Γ_i| ≤ M_i2"]
    );
}
