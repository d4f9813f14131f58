//! Layered TOML settings: the built-in `configs/default.toml` with a user's file merged over it,
//! table by table (what `ringaug --config` and the Python `Augmenter(config=...)` both resolve).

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
