//! The settings an `Augmenter` needs, resolved as `ringaug --config FILE` resolves them: the
//! built-in `configs/default.toml`, the user's file merged over it, unknown keys refused.

use ringaug_recompose::RecomposeConfig;
use serde::Deserialize;
use std::path::Path;

const DEFAULTS: &str = include_str!("../../../configs/default.toml");

/// `[recompose]` and `[export] size`.
pub struct Resolved {
    /// Recomposition.
    pub recompose: RecomposeConfig,
    /// `[export] size`.
    pub size: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Export {
    size: String,
    #[allow(dead_code)]
    jpeg_quality: u8,
}

/// Resolve, naming the file and the key on error.
pub fn resolve(config: Option<&Path>) -> Result<Resolved, String> {
    let mut table: toml::Table =
        DEFAULTS.parse().map_err(|e| format!("built-in configs/default.toml: {e}"))?;
    let name = config.map_or_else(|| "(defaults)".to_string(), |p| p.display().to_string());
    if let Some(p) = config {
        let text = std::fs::read_to_string(p).map_err(|e| format!("reading config {name}: {e}"))?;
        let over: toml::Table = text.parse().map_err(|e| format!("parsing config {name}: {e}"))?;
        let known = ["decode", "inspect", "build", "ground", "freespace", "recompose", "export"];
        if let Some(k) = over.keys().find(|k| !known.contains(&k.as_str())) {
            return Err(format!("config {name}: unknown section [{k}]"));
        }
        ringaug_export::settings::merge(&mut table, over);
    }
    let section = |key: &str| table.get(key).cloned().ok_or_else(|| format!("config {name}: no [{key}]"));
    let recompose: RecomposeConfig =
        section("recompose")?.try_into().map_err(|e| format!("config {name}: [recompose]: {e}"))?;
    recompose.validate().map_err(|e| format!("config {name}: {e}"))?;
    let export: Export =
        section("export")?.try_into().map_err(|e| format!("config {name}: [export]: {e}"))?;
    Ok(Resolved { recompose, size: export.size })
}
