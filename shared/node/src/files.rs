//! The experiment file on disk: read here, parsed and checked by `mdb_experiment`.

use mdb_experiment::{Config, ConfigError};
use std::path::Path;

fn read(path: &Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|e| ConfigError::about(Some(path), "file", format!("cannot be read: {e}")))
}

/// Reads and validates an experiment file.
pub fn load_config(path: &Path) -> Result<Config, ConfigError> {
    Config::from_toml_str(&read(path)?, Some(path))
}

/// Reads an experiment file without the range checks, for a caller that changes some values
/// (command-line overrides) and validates the result itself.
pub fn load_config_unchecked(path: &Path) -> Result<Config, ConfigError> {
    Config::parse(&read(path)?, Some(path))
}
