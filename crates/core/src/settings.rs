//! Layered TOML settings, resolved in this one place for the CLI, the Python package and the
//! fuzz targets: the built-in `configs/default.toml` (the paper's defaults) with a user's file
//! merged over it, table by table; a section the defaults do not have is refused. Each consumer
//! then reads the sections it needs into its own validated types ([`Layered::section`]).

use serde::de::DeserializeOwned;
use std::path::Path;

/// `configs/default.toml`, compiled in so that every binary works from any directory.
pub const DEFAULTS: &str = include_str!("../../../configs/default.toml");

/// Why the settings could not be resolved; names the file and the section.
#[derive(Debug, thiserror::Error)]
pub enum SettingsError {
    /// The file could not be read.
    #[error("reading config {name}: {source}")]
    Read {
        /// The file.
        name: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The file is not TOML.
    #[error("parsing config {name}: {message}")]
    Parse {
        /// The file.
        name: String,
        /// Why.
        message: String,
    },
    /// A section the defaults do not have (a typo, or another program's settings).
    #[error("config {name}: unknown section [{section}] (known: {known})")]
    UnknownSection {
        /// The file.
        name: String,
        /// The section.
        section: String,
        /// The sections of the defaults.
        known: String,
    },
    /// A section could not be read into its type (an unknown key, a wrong type).
    #[error("config {name}: [{section}]: {message}")]
    Section {
        /// The file.
        name: String,
        /// The section.
        section: String,
        /// Why.
        message: String,
    },
}

/// The defaults with a user's file merged over them.
#[derive(Clone, Debug)]
pub struct Layered {
    /// The merged settings.
    pub table: toml::Table,
    /// The user's file (or `(defaults)`), for messages.
    pub name: String,
}

/// The defaults, overridden by the file at `path` if given.
pub fn resolve(path: Option<&Path>) -> Result<Layered, SettingsError> {
    let name = path.map_or_else(|| "(defaults)".to_string(), |p| p.display().to_string());
    let text = match path {
        Some(p) => Some(
            std::fs::read_to_string(p)
                .map_err(|source| SettingsError::Read { name: name.clone(), source })?,
        ),
        None => None,
    };
    resolve_text(&name, text.as_deref())
}

/// The defaults, overridden by the TOML `text` (named `name` in messages) if given.
pub fn resolve_text(name: &str, text: Option<&str>) -> Result<Layered, SettingsError> {
    let mut table: toml::Table = DEFAULTS.parse().map_err(|e: toml::de::Error| SettingsError::Parse {
        name: "built-in configs/default.toml".into(),
        message: e.to_string(),
    })?;
    if let Some(text) = text {
        let over: toml::Table = text.parse().map_err(|e: toml::de::Error| SettingsError::Parse {
            name: name.into(),
            message: e.to_string(),
        })?;
        if let Some(section) = over.keys().find(|k| !table.contains_key(*k)) {
            return Err(SettingsError::UnknownSection {
                name: name.into(),
                section: section.clone(),
                known: table.keys().cloned().collect::<Vec<_>>().join(", "),
            });
        }
        merge(&mut table, over);
    }
    Ok(Layered { table, name: name.into() })
}

impl Layered {
    /// Section `key` read into `T` (whose own checks, such as unknown keys, apply).
    pub fn section<T: DeserializeOwned>(&self, key: &str) -> Result<T, SettingsError> {
        let err = |message: String| SettingsError::Section {
            name: self.name.clone(),
            section: key.into(),
            message,
        };
        let value = self.table.get(key).cloned().ok_or_else(|| err("missing".into()))?;
        value.try_into().map_err(|e: toml::de::Error| err(e.message().to_string()))
    }
}

/// Merge `over` into `base`: tables recursively, any other value replaced.
pub fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_file_overrides_the_defaults_and_bad_files_are_named() {
        let l = resolve_text("my.toml", Some("[recompose.rig]\nenabled = false\n"))
            .unwrap_or_else(|e| panic!("{e}"));
        let rig = &l.table["recompose"]["rig"];
        assert_eq!(rig["enabled"].as_bool(), Some(false));
        // The rest of the section stays the defaults'.
        assert!(rig.get("max_draws").is_some() && l.table["recompose"].get("r_empty").is_some());
        let e = resolve_text("my.toml", Some("[recompse]\nr_empty = 1\n")).err().map(|e| e.to_string());
        assert!(e.as_deref().is_some_and(|e| e.contains("my.toml") && e.contains("[recompse]")), "{e:?}");
        let e = resolve_text("my.toml", Some("[recompose\n")).err().map(|e| e.to_string());
        assert!(e.as_deref().is_some_and(|e| e.starts_with("parsing config my.toml")), "{e:?}");
        #[derive(serde::Deserialize, Debug)]
        #[serde(deny_unknown_fields)]
        #[allow(dead_code)]
        struct Export {
            size: String,
            jpeg_quality: u8,
        }
        let l =
            resolve_text("my.toml", Some("[export]\nsize = \"160x320\"\n")).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(l.section::<Export>("export").map(|e| e.size).ok().as_deref(), Some("160x320"));
        let l = resolve_text("my.toml", Some("[export]\nsise = 1\n")).unwrap_or_else(|e| panic!("{e}"));
        let e = l.section::<Export>("export").unwrap_err().to_string();
        assert!(e.contains("my.toml") && e.contains("[export]") && e.contains("sise"), "{e}");
    }
}
