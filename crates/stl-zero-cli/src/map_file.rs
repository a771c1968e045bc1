//! Maps from files: the text form or the JSON form, told apart by the first character.

use std::path::Path;

use stl_maze::Maze;

use crate::error::CliError;

/// Reads a map: JSON when the file starts with `{`, else the text form with `cell_size`.
pub fn load_map(path: &Path, cell_size: f64) -> Result<Maze, CliError> {
    let text = std::fs::read_to_string(path)?;
    if text.trim_start().starts_with('{') {
        Ok(serde_json::from_str(&text)?)
    } else {
        Ok(Maze::from_text(&text, cell_size)?)
    }
}
