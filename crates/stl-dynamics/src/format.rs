//! The dataset file format, version 2: compact, checked, and readable as a stream.
//!
//! ```text
//! magic    8 bytes  "STLZDATA"
//! version  u32 LE   2 (1: the same without the configuration's building fields; still read)
//! frames   repeated: tag u8, length u32 LE, payload (postcard)
//!            tag 1: DatasetConfig   (exactly once, first)
//!            tag 2: Maze            (map k is the k-th map frame)
//!            tag 3: Trajectory
//!            tag 255: end, payload (maps: u64, trajectories: u64), the counts written
//! ```
//!
//! A reader checks the magic, the version, every frame's length, and at the end the counts, so a
//! truncated or mixed-up file is a typed error, never a silent short read.

use std::io::{Read, Write};

use serde::{Deserialize, Serialize};
use stl_maze::Maze;

use crate::data::{Dataset, DatasetConfig, Trajectory};
use crate::error::DynamicsError;

/// The file magic.
pub const MAGIC: &[u8; 8] = b"STLZDATA";
/// The format version this build writes (it reads version 1 too).
pub const FORMAT_VERSION: u32 = 2;
/// Largest frame accepted (a corrupt length must not allocate gigabytes).
const MAX_FRAME: u32 = 1 << 28;

const TAG_CONFIG: u8 = 1;
const TAG_MAP: u8 = 2;
const TAG_TRAJECTORY: u8 = 3;
const TAG_END: u8 = 255;

/// One item of a dataset stream.
#[derive(Clone, Debug, PartialEq)]
pub enum Record {
    /// The map of the next index.
    Map(Maze),
    /// A trajectory.
    Trajectory(Trajectory),
}

#[derive(Serialize, Deserialize)]
struct End {
    maps: u64,
    trajectories: u64,
}

fn frame<W: Write>(w: &mut W, tag: u8, payload: &impl Serialize) -> Result<(), DynamicsError> {
    let bytes = postcard::to_stdvec(payload)
        .map_err(|e| DynamicsError::Corrupt(format!("cannot encode: {e}")))?;
    w.write_all(&[tag])?;
    w.write_all(&(bytes.len() as u32).to_le_bytes())?;
    w.write_all(&bytes)?;
    Ok(())
}

/// Writes a dataset.
pub fn write_dataset<W: Write>(data: &Dataset, mut w: W) -> Result<(), DynamicsError> {
    w.write_all(MAGIC)?;
    w.write_all(&FORMAT_VERSION.to_le_bytes())?;
    frame(&mut w, TAG_CONFIG, &data.config)?;
    for m in &data.maps {
        frame(&mut w, TAG_MAP, m)?;
    }
    for t in &data.trajectories {
        frame(&mut w, TAG_TRAJECTORY, t)?;
    }
    frame(
        &mut w,
        TAG_END,
        &End {
            maps: data.maps.len() as u64,
            trajectories: data.trajectories.len() as u64,
        },
    )?;
    w.flush()?;
    Ok(())
}

/// Reads a dataset file frame by frame: the configuration up front, then an iterator of
/// [`Record`]s that ends after the end frame's counts check out.
pub struct DatasetReader<R: Read> {
    reader: R,
    config: DatasetConfig,
    maps: u64,
    trajectories: u64,
    done: bool,
}

fn read_exact_or<R: Read>(r: &mut R, buf: &mut [u8], what: &str) -> Result<(), DynamicsError> {
    r.read_exact(buf).map_err(|e| {
        if e.kind() == std::io::ErrorKind::UnexpectedEof {
            DynamicsError::Corrupt(format!("file ends inside {what}"))
        } else {
            DynamicsError::Io(e)
        }
    })
}

fn read_frame<R: Read>(r: &mut R) -> Result<(u8, Vec<u8>), DynamicsError> {
    let mut head = [0u8; 5];
    read_exact_or(r, &mut head, "a frame header (no end frame)")?;
    let len = u32::from_le_bytes([head[1], head[2], head[3], head[4]]);
    if len > MAX_FRAME {
        return Err(DynamicsError::Corrupt(format!("frame of {len} bytes")));
    }
    let mut payload = vec![0u8; len as usize];
    read_exact_or(r, &mut payload, "a frame")?;
    Ok((head[0], payload))
}

fn decode<'a, T: Deserialize<'a>>(bytes: &'a [u8], what: &str) -> Result<T, DynamicsError> {
    postcard::from_bytes(bytes).map_err(|e| DynamicsError::Corrupt(format!("bad {what}: {e}")))
}

impl<R: Read> DatasetReader<R> {
    /// Checks the magic and version and reads the configuration.
    pub fn new(mut reader: R) -> Result<Self, DynamicsError> {
        let mut magic = [0u8; 12];
        read_exact_or(&mut reader, &mut magic, "the file header").map_err(|_| {
            DynamicsError::Format {
                expected: FORMAT_VERSION,
                found: "a file shorter than the header".into(),
            }
        })?;
        if &magic[..8] != MAGIC {
            return Err(DynamicsError::Format {
                expected: FORMAT_VERSION,
                found: "no STLZDATA magic".into(),
            });
        }
        let version = u32::from_le_bytes([magic[8], magic[9], magic[10], magic[11]]);
        if version != FORMAT_VERSION && version != 1 {
            return Err(DynamicsError::Format {
                expected: FORMAT_VERSION,
                found: format!("version {version}"),
            });
        }
        let (tag, payload) = read_frame(&mut reader)?;
        if tag != TAG_CONFIG {
            return Err(DynamicsError::Corrupt(
                "the first frame is not the configuration".into(),
            ));
        }
        let config = if version == 1 {
            // Version 1's configuration is version 2's without the trailing building fields;
            // postcard writes a struct's fields one after another, so appending theirs for
            // "no buildings" decodes it.
            let none = DatasetConfig::default();
            let mut full = payload;
            full.extend(
                postcard::to_stdvec(&(none.buildings, &none.building_sizes))
                    .map_err(|e| DynamicsError::Corrupt(format!("cannot encode: {e}")))?,
            );
            decode(&full, "configuration")?
        } else {
            decode(&payload, "configuration")?
        };
        Ok(DatasetReader {
            reader,
            config,
            maps: 0,
            trajectories: 0,
            done: false,
        })
    }

    /// The configuration that produced the data.
    pub fn config(&self) -> &DatasetConfig {
        &self.config
    }

    fn next_record(&mut self) -> Result<Option<Record>, DynamicsError> {
        let (tag, payload) = read_frame(&mut self.reader)?;
        match tag {
            TAG_MAP => {
                self.maps += 1;
                Ok(Some(Record::Map(decode(&payload, "map")?)))
            }
            TAG_TRAJECTORY => {
                self.trajectories += 1;
                let t: Trajectory = decode(&payload, "trajectory")?;
                if u64::from(t.map) >= self.maps {
                    return Err(DynamicsError::Corrupt(format!(
                        "trajectory on map {} before that map",
                        t.map
                    )));
                }
                Ok(Some(Record::Trajectory(t)))
            }
            TAG_END => {
                let end: End = decode(&payload, "end frame")?;
                if end.maps != self.maps || end.trajectories != self.trajectories {
                    return Err(DynamicsError::Corrupt(format!(
                        "end frame counts {} maps and {} trajectories, the file has {} and {}",
                        end.maps, end.trajectories, self.maps, self.trajectories
                    )));
                }
                self.done = true;
                Ok(None)
            }
            t => Err(DynamicsError::Corrupt(format!("unknown frame tag {t}"))),
        }
    }
}

impl<R: Read> Iterator for DatasetReader<R> {
    type Item = Result<Record, DynamicsError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        match self.next_record() {
            Ok(Some(r)) => Some(Ok(r)),
            Ok(None) => None,
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}

/// Reads a whole dataset into memory.
pub fn read_dataset<R: Read>(r: R) -> Result<Dataset, DynamicsError> {
    let mut reader = DatasetReader::new(r)?;
    let config = reader.config().clone();
    let (mut maps, mut trajectories) = (Vec::new(), Vec::new());
    for rec in &mut reader {
        match rec? {
            Record::Map(m) => maps.push(m),
            Record::Trajectory(t) => trajectories.push(t),
        }
    }
    Ok(Dataset {
        config,
        maps,
        trajectories,
    })
}
