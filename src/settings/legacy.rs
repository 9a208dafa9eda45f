//! Configuration files written by earlier versions, read as today's: the camera's blur was
//! `ddm.pca_blur` before it became the system's `frame_blur`, and `warm_start` (always off
//! but in one measurement) and its `warm_max_steps` are gone (docs/results.md, "Warm
//! starts").

use std::path::Path;

use super::config::LearnConfig;
use crate::{Error, Result};

/// A configuration file as a TOML table, in today's keys.
pub(crate) fn read_table(path: &Path) -> Result<toml::Table> {
    let table: toml::Table = crate::config::read_toml(path)?;
    today(table).map_err(|message| Error::Corrupt {
        path: path.to_path_buf(),
        message,
    })
}

/// A run's `config.toml` (or a file of the same form), in today's keys.
pub(crate) fn read_config(path: &Path) -> Result<LearnConfig> {
    let table: toml::Table = crate::config::read_toml(path)?;
    if !is_legacy(&table) {
        return crate::config::read_toml(path);
    }
    let corrupt = |message: String| Error::Corrupt {
        path: path.to_path_buf(),
        message,
    };
    toml::Value::Table(today(table).map_err(corrupt)?)
        .try_into()
        .map_err(|e: toml::de::Error| corrupt(e.message().trim().to_string()))
}

fn is_legacy(table: &toml::Table) -> bool {
    table.contains_key("warm_start")
        || table.contains_key("warm_max_steps")
        || table
            .get("ddm")
            .and_then(toml::Value::as_table)
            .is_some_and(|ddm| ddm.contains_key("pca_blur"))
}

/// `table` with its earlier keys moved to today's; a run that warm-started cannot be read as
/// one that did not.
fn today(mut table: toml::Table) -> std::result::Result<toml::Table, String> {
    if table.remove("warm_start") == Some(toml::Value::Boolean(true)) {
        return Err(
            "written with warm_start = true, which p2t no longer has (docs/results.md, \"Warm \
             starts\"): start a new run"
                .into(),
        );
    }
    table.remove("warm_max_steps");
    let blur = table
        .get_mut("ddm")
        .and_then(toml::Value::as_table_mut)
        .and_then(|ddm| ddm.remove("pca_blur"));
    if let Some(blur) = blur {
        if let Some(system) = table.get_mut("system").and_then(toml::Value::as_table_mut) {
            system.insert("frame_blur".into(), blur);
        } else if blur.as_float().is_some_and(|b| b != 0.0) {
            return Err(
                "ddm.pca_blur is now the system's frame_blur: set system.frame_blur".into(),
            );
        }
    }
    Ok(table)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_earlier_config_reads_as_todays() {
        let mut tree =
            toml::Value::try_from(LearnConfig::for_preset(crate::env::Preset::Pendulum)).unwrap();
        let table = tree.as_table_mut().unwrap();
        table.insert("warm_start".into(), false.into());
        table.insert("warm_max_steps".into(), 10_000.into());
        table["ddm"]
            .as_table_mut()
            .unwrap()
            .insert("pca_blur".into(), 16.0.into());
        table["system"].as_table_mut().unwrap().remove("frame_blur");
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("config.toml");
        std::fs::write(&path, toml::to_string(&tree).unwrap()).unwrap();
        let config = read_config(&path).unwrap();
        assert_eq!(config.system.frame_blur, 16.0);

        let table = tree.as_table_mut().unwrap();
        table.insert("warm_start".into(), true.into());
        std::fs::write(&path, toml::to_string(&tree).unwrap()).unwrap();
        let err = read_config(&path).unwrap_err().to_string();
        assert!(err.contains("warm_start = true"), "{err}");
    }
}
