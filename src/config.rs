//! Configuration files and `--set key=value` overrides, for any serde configuration struct.
//!
//! A configuration is edited as a TOML tree: the struct is serialised, each override replaces
//! one existing leaf (an unknown key is an error that names it and lists its siblings), and the
//! tree is deserialised back so the struct's own `deny_unknown_fields` and types apply.

use serde::de::DeserializeOwned;
use serde::Serialize;
use std::path::Path;

use crate::{Error, Result};

/// Reads a TOML configuration file into `T`.
pub(crate) fn read_toml<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    toml::from_str(&text).map_err(|e| Error::Parse {
        path: path.to_path_buf(),
        line: line_of(&text, e.span().map_or(0, |s| s.start)),
        message: e.message().trim().to_string(),
    })
}

/// Renders `value` as TOML.
pub fn to_toml<T: Serialize>(value: &T) -> Result<String> {
    toml::to_string_pretty(value)
        .map_err(|e| Error::invalid(format!("cannot write configuration: {e}")))
}

/// Writes an `f32` setting as the shortest decimal that reads back to it: `lr = 0.002` in
/// `config.toml`, not `0.0020000000949949026`, the `f64` nearest the `f32`, so that the file
/// shows the numbers as a person types them. (The field deserialises as ever: the `f32`
/// nearest 0.002 is the value written.)
pub(crate) fn f32_as_typed<S: serde::Serializer>(
    value: &f32,
    serializer: S,
) -> std::result::Result<S::Ok, S::Error> {
    let typed = value.to_string().parse().unwrap_or(f64::from(*value));
    serializer.serialize_f64(typed)
}

/// Applies `key=value` overrides (dotted keys for nested tables, e.g. `train.batch_size=64`).
pub fn apply_overrides<T: Serialize + DeserializeOwned>(
    base: &T,
    overrides: &[String],
) -> Result<T> {
    let mut tree =
        toml::Value::try_from(base).map_err(|e| Error::invalid(format!("configuration: {e}")))?;
    let mut config = None;
    for item in overrides {
        let (key, raw) = item
            .split_once('=')
            .ok_or_else(|| Error::invalid(format!("--set expects key=value, got '{item}'")))?;
        set_leaf(&mut tree, key.trim(), raw.trim())?;
        // Deserialise after each override, so that a value of the right TOML type but out of
        // the field's range (a negative count) is reported with its key.
        config = Some(tree.clone().try_into().map_err(|e: toml::de::Error| {
            Error::invalid(format!("{}: {}", key.trim(), e.message().trim()))
        })?);
    }
    match config {
        Some(config) => Ok(config),
        None => tree
            .try_into()
            .map_err(|e: toml::de::Error| Error::invalid(e.message().trim().to_string())),
    }
}

/// Replaces the leaf at dotted `key` with `raw`, parsed as a TOML value of the leaf's type.
fn set_leaf(tree: &mut toml::Value, key: &str, raw: &str) -> Result<()> {
    let mut node = tree;
    let parts: Vec<&str> = key.split('.').collect();
    for (depth, part) in parts.iter().enumerate() {
        let table = node.as_table_mut().ok_or_else(|| {
            Error::invalid(format!(
                "unknown key '{key}': '{}' is not a table",
                parts[..depth].join(".")
            ))
        })?;
        if !table.contains_key(*part) {
            let mut known: Vec<&String> = table.keys().collect();
            known.sort();
            let known: Vec<&str> = known.iter().map(|k| k.as_str()).collect();
            let meant = (depth == 0)
                .then(|| section_holding(table, part))
                .flatten()
                .map(|section| format!("; did you mean {section}.{key}?"))
                .unwrap_or_default();
            return Err(Error::invalid(format!(
                "unknown key '{key}' (known{}: {}){meant}",
                if depth == 0 {
                    String::new()
                } else {
                    format!(" in {}", parts[..depth].join("."))
                },
                known.join(", ")
            )));
        }
        node = table
            .get_mut(*part)
            .ok_or_else(|| Error::invalid(format!("unknown key '{key}'")))?;
    }
    *node = parse_like(node, raw).map_err(|m| Error::invalid(format!("{key}: {m}")))?;
    Ok(())
}

/// The table of `tree` whose own keys include `key`: the section a key written without one
/// (`max_iter` for `nmpc.max_iter`) belongs to.
fn section_holding(tree: &toml::Table, key: &str) -> Option<String> {
    tree.iter()
        .find(|(_, value)| value.as_table().is_some_and(|t| t.contains_key(key)))
        .map(|(name, _)| name.clone())
}

/// Parses `raw` as TOML and coerces it to the type of `current` where that is lossless
/// (an integer for a float field; a bare word for a string field).
fn parse_like(current: &toml::Value, raw: &str) -> std::result::Result<toml::Value, String> {
    let parsed = format!("v = {raw}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"));
    match (current, parsed) {
        (toml::Value::String(_), Some(toml::Value::String(s))) => Ok(toml::Value::String(s)),
        (toml::Value::String(_), _) => Ok(toml::Value::String(raw.to_string())),
        (toml::Value::Float(_), Some(toml::Value::Integer(i))) => Ok(toml::Value::Float(i as f64)),
        (_, Some(v)) if v.same_type(current) => Ok(v),
        (_, _) => Err(format!("'{raw}' is not of type {}", current.type_str())),
    }
}

/// 1-based line number of byte `offset` in `text`.
fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Serialize, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        rate: f64,
        steps: u64,
        name: String,
    }

    #[derive(Debug, Serialize, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Outer {
        seed: u64,
        inner: Inner,
    }

    fn base() -> Outer {
        Outer {
            seed: 1,
            inner: Inner {
                rate: 0.5,
                steps: 10,
                name: "a".into(),
            },
        }
    }

    #[test]
    fn overrides_replace_leaves() {
        let sets = [
            "inner.rate=2".to_string(),
            "seed=7".into(),
            "inner.name=bee".into(),
        ];
        let c = apply_overrides(&base(), &sets).unwrap();
        assert_eq!(c.inner.rate, 2.0);
        assert_eq!(c.seed, 7);
        assert_eq!(c.inner.name, "bee");
    }

    #[test]
    fn unknown_keys_and_bad_values_are_named() {
        let err = apply_overrides(&base(), &["inner.rat=2".to_string()])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("unknown key 'inner.rat'") && err.contains("rate, steps"),
            "{err}"
        );
        let err = apply_overrides(&base(), &["inner.steps=many".to_string()])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("inner.steps") && err.contains("not of type integer"),
            "{err}"
        );
        let err = apply_overrides(&base(), &["seed".to_string()])
            .unwrap_err()
            .to_string();
        assert!(err.contains("key=value"), "{err}");
    }

    #[test]
    fn f32_settings_are_written_as_typed_and_read_back_to_the_same_value() {
        let config = crate::settings::LearnConfig::for_preset(crate::env::Preset::Pendulum);
        let text = to_toml(&config).unwrap();
        for line in [
            "lr = 0.002\n",
            "beta1 = 0.9\n",
            "beta2 = 0.999\n",
            "eps = 0.00000001\n",
        ] {
            assert!(text.contains(line), "{line:?} not in:\n{text}");
        }
        let back: crate::settings::LearnConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, config);
        let odd = [
            "train.lr=0.0003".to_string(),
            "train.alpha=0.1".into(),
            "train.eps=3.4e38".into(),
        ];
        let edited = apply_overrides(&config, &odd).unwrap();
        let again: crate::settings::LearnConfig =
            toml::from_str(&to_toml(&edited).unwrap()).unwrap();
        assert_eq!(again, edited);
        assert_eq!(again.train.lr, 0.0003f32);
    }
}
