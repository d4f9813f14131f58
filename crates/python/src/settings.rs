//! The settings an `Augmenter` needs, resolved as `ringaug --config FILE` resolves them
//! (`ringaug_core::settings`: the built-in `configs/default.toml`, the user's file merged over it,
//! unknown sections and keys refused).

use ringaug_recompose::RecomposeConfig;
use serde::Deserialize;
use std::path::Path;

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
    let layered = ringaug_core::settings::resolve(config).map_err(|e| e.to_string())?;
    let recompose: RecomposeConfig = layered.section("recompose").map_err(|e| e.to_string())?;
    recompose.validate().map_err(|e| format!("config {}: {e}", layered.name))?;
    let export: Export = layered.section("export").map_err(|e| e.to_string())?;
    Ok(Resolved { recompose, size: export.size })
}
