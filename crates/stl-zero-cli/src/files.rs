//! Reading and writing the command line's files, each error naming its file; `-` reads
//! standard input.

use std::io::Read;
use std::path::Path;

use serde::de::DeserializeOwned;

use crate::error::CliError;

/// A file's text, or standard input's for `-`.
pub fn read_input(path: &Path) -> Result<String, CliError> {
    if path == Path::new("-") {
        let mut text = String::new();
        std::io::stdin().read_to_string(&mut text)?;
        Ok(text)
    } else {
        std::fs::read_to_string(path).map_err(|e| file_error(path, e))
    }
}

/// The JSON value of `text`, read from `path`.
pub fn parse_json<T: DeserializeOwned>(text: &str, path: &Path) -> Result<T, CliError> {
    serde_json::from_str(text).map_err(|source| CliError::JsonFile {
        file: path.to_path_buf(),
        source,
    })
}

/// The JSON value of the file at `path` (`-`: standard input).
pub fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T, CliError> {
    parse_json(&read_input(path)?, path)
}

/// Writes `contents` to `path`.
pub fn write_file(path: &Path, contents: impl AsRef<[u8]>) -> Result<(), CliError> {
    std::fs::write(path, contents).map_err(|e| file_error(path, e))
}

/// The error of an I/O failure on `path`.
pub fn file_error(path: &Path, source: std::io::Error) -> CliError {
    CliError::File {
        file: path.to_path_buf(),
        source,
    }
}
