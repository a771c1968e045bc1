//! ROS map_server maps: a `map.yaml` with its PGM or PNG image, read as map_server reads it.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::occupancy::{OCCUPANCY_FREE, OCCUPANCY_OCCUPIED, OCCUPANCY_UNKNOWN, OccupancyGrid};

/// How map_server turns a pixel's occupancy `occ` (from its shade, see [`MapYaml::negate`])
/// into a value.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MapMode {
    /// `occ > occupied_thresh`: 100; `occ < free_thresh`: 0; otherwise unknown (-1). An alpha
    /// channel is averaged in with the colour channels.
    #[default]
    Trinary,
    /// As trinary, except that values between the thresholds scale linearly to 0..100, and a
    /// pixel that is not fully opaque is unknown.
    Scale,
    /// The pixel's shade times 255 is the value when it lies in 0..=100; otherwise unknown.
    Raw,
}

/// The metadata of a map_server `map.yaml`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapYaml {
    /// The image file, relative to the YAML file's folder unless absolute.
    pub image: PathBuf,
    /// Metres per pixel.
    pub resolution: f64,
    /// Map coordinates of the bottom-left pixel's corner; the yaw must be 0 (see
    /// [`RosMapProblem::RotatedOrigin`]).
    pub origin: [f64; 3],
    /// Whether dark pixels are free rather than occupied: `occ = shade` instead of `1 - shade`.
    pub negate: bool,
    /// Above this occupancy a pixel is occupied.
    pub occupied_thresh: f64,
    /// Below this occupancy a pixel is free.
    pub free_thresh: f64,
    /// The value mode.
    pub mode: MapMode,
}

/// What is wrong with a ROS map file ([`RosMapError`] names the file).
#[derive(Clone, Debug, PartialEq, Error)]
pub enum RosMapProblem {
    /// The file could not be read.
    #[error("cannot read it: {0}")]
    Io(String),
    /// A line that is not `key: value` in the flat YAML map_server writes.
    #[error("line {line}: {reason}")]
    Yaml {
        /// 1-based line.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A key map_server needs is missing.
    #[error("no `{0}` key")]
    MissingKey(&'static str),
    /// A key with a value of the wrong kind or range.
    #[error("line {line}: `{key}: {value}` {reason}")]
    BadValue {
        /// 1-based line.
        line: usize,
        /// The key.
        key: &'static str,
        /// The value as written.
        value: String,
        /// What it should be.
        reason: String,
    },
    /// Thresholds out of order or outside `[0, 1]`.
    #[error("need 0 <= free_thresh ({free}) < occupied_thresh ({occupied}) <= 1")]
    Thresholds {
        /// `free_thresh`.
        free: f64,
        /// `occupied_thresh`.
        occupied: f64,
    },
    /// A rotated origin, which this planner's axis-aligned grid cannot represent.
    #[error("origin yaw {0} rad: only maps with yaw 0 are supported")]
    RotatedOrigin(f64),
    /// An image this reader does not decode.
    #[error("unsupported image: {0}")]
    UnsupportedImage(String),
    /// An image that does not decode.
    #[error("bad image: {0}")]
    BadImage(String),
}

/// A ROS map file that cannot be loaded: the file and what is wrong with it.
#[derive(Clone, Debug, PartialEq, Error)]
#[error("{}: {problem}", file.display())]
pub struct RosMapError {
    /// The YAML or image file.
    pub file: PathBuf,
    /// What is wrong.
    pub problem: RosMapProblem,
}

/// Loads a map_server map: the YAML at `path`, then its image, interpreted as map_server does
/// (image row 0 is the top; the grid's row 0 the bottom).
///
/// ```
/// let dir = std::env::temp_dir().join(format!("stlz-doc-ros-{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// // Two pixels, top row black (occupied), bottom row white (free).
/// std::fs::write(dir.join("m.pgm"), b"P5 1 2 255\n\x00\xff").unwrap();
/// std::fs::write(dir.join("map.yaml"), "image: m.pgm\nresolution: 0.05\norigin: [-2.0, 1.0, 0.0]\n").unwrap();
/// let grid = stl_maze::load_ros_map(&dir.join("map.yaml")).unwrap();
/// assert_eq!((grid.width(), grid.height(), grid.resolution()), (1, 2, 0.05));
/// assert_eq!(grid.data(), &[0, 100]); // row 0 is the bottom
/// ```
pub fn load_ros_map(path: &Path) -> Result<OccupancyGrid, RosMapError> {
    let text = std::fs::read_to_string(path).map_err(|e| RosMapError {
        file: path.to_path_buf(),
        problem: RosMapProblem::Io(e.to_string()),
    })?;
    let meta = MapYaml::parse(&text).map_err(|problem| RosMapError {
        file: path.to_path_buf(),
        problem,
    })?;
    let image = if meta.image.is_absolute() {
        meta.image.clone()
    } else {
        path.parent().unwrap_or(Path::new("")).join(&meta.image)
    };
    let fail = |problem| RosMapError {
        file: image.clone(),
        problem,
    };
    let bytes = std::fs::read(&image).map_err(|e| fail(RosMapProblem::Io(e.to_string())))?;
    let pixels = Pixels::decode(&bytes).map_err(fail)?;
    Ok(meta.interpret(&pixels))
}

impl MapYaml {
    /// Reads the flat `key: value` YAML that map_server writes (comments, quoted or plain
    /// scalars, one-line `[a, b, c]` lists; other keys are ignored). `image`, `resolution` and
    /// `origin` are required; `negate` defaults to 0, `mode` to trinary, and the thresholds to
    /// map_saver's 0.65 and 0.25.
    ///
    /// ```
    /// use stl_maze::{MapMode, MapYaml};
    /// let m = MapYaml::parse("image: m.pgm\nresolution: 0.05\norigin: [-1.5, 2, 0.0]\nnegate: 0\n").unwrap();
    /// assert_eq!((m.resolution, m.origin, m.mode), (0.05, [-1.5, 2.0, 0.0], MapMode::Trinary));
    /// ```
    pub fn parse(text: &str) -> Result<MapYaml, RosMapProblem> {
        let mut image = None;
        let mut resolution = None;
        let mut origin = None;
        let mut meta = MapYaml {
            image: PathBuf::new(),
            resolution: 0.0,
            origin: [0.0; 3],
            negate: false,
            occupied_thresh: 0.65,
            free_thresh: 0.25,
            mode: MapMode::Trinary,
        };
        for (k, raw) in text.lines().enumerate() {
            let line = k + 1;
            let content = strip_comment(raw);
            if content.trim().is_empty() || content.trim() == "---" {
                continue;
            }
            let Some((key, value)) = content.split_once(':') else {
                return Err(RosMapProblem::Yaml {
                    line,
                    reason: format!("`{}` is not `key: value`", content.trim()),
                });
            };
            let value = unquote(value.trim());
            let bad = |key: &'static str, reason: &str| RosMapProblem::BadValue {
                line,
                key,
                value: value.to_string(),
                reason: reason.to_string(),
            };
            match key.trim() {
                "image" if !value.is_empty() => image = Some(PathBuf::from(value)),
                "image" => return Err(bad("image", "names no file")),
                "resolution" => match value.parse::<f64>() {
                    Ok(r) if r.is_finite() && r > 0.0 => resolution = Some(r),
                    _ => return Err(bad("resolution", "is not a positive number of metres")),
                },
                "origin" => {
                    let o = parse_list(value)
                        .filter(|o| (2..=3).contains(&o.len()))
                        .ok_or_else(|| bad("origin", "is not a list [x, y, yaw] of numbers"))?;
                    origin = Some([o[0], o[1], o.get(2).copied().unwrap_or(0.0)]);
                }
                "negate" => {
                    meta.negate = match value {
                        "0" | "false" | "False" | "no" => false,
                        "1" | "true" | "True" | "yes" => true,
                        _ => return Err(bad("negate", "is not 0 or 1")),
                    }
                }
                "occupied_thresh" => {
                    meta.occupied_thresh = value
                        .parse()
                        .map_err(|_| bad("occupied_thresh", "is not a number"))?;
                }
                "free_thresh" => {
                    meta.free_thresh = value
                        .parse()
                        .map_err(|_| bad("free_thresh", "is not a number"))?;
                }
                "mode" => {
                    meta.mode = match value {
                        "trinary" => MapMode::Trinary,
                        "scale" => MapMode::Scale,
                        "raw" => MapMode::Raw,
                        _ => return Err(bad("mode", "is not trinary, scale or raw")),
                    }
                }
                _ => {}
            }
        }
        meta.image = image.ok_or(RosMapProblem::MissingKey("image"))?;
        meta.resolution = resolution.ok_or(RosMapProblem::MissingKey("resolution"))?;
        meta.origin = origin.ok_or(RosMapProblem::MissingKey("origin"))?;
        let (free, occupied) = (meta.free_thresh, meta.occupied_thresh);
        if !(0.0 <= free && free < occupied && occupied <= 1.0) {
            return Err(RosMapProblem::Thresholds { free, occupied });
        }
        if meta.origin[2] != 0.0 {
            return Err(RosMapProblem::RotatedOrigin(meta.origin[2]));
        }
        Ok(meta)
    }

    /// The value map_server gives a pixel of `shade` (0 black to 1 white, the mean of its
    /// colour channels) and `alpha` (1 opaque).
    ///
    /// ```
    /// use stl_maze::{MapMode, MapYaml};
    /// let mut m = MapYaml::parse("image: m.pgm\nresolution: 1\norigin: [0, 0, 0]").unwrap();
    /// assert_eq!(m.value(0.0, 1.0), 100); // black: occupied
    /// assert_eq!(m.value(1.0, 1.0), 0); // white: free
    /// assert_eq!(m.value(0.5, 1.0), -1); // grey: unknown
    /// m.mode = MapMode::Scale;
    /// assert_eq!(m.value(0.55, 1.0), 50); // occ 0.45, halfway between 0.25 and 0.65
    /// ```
    pub fn value(&self, shade: f64, alpha: f64) -> i8 {
        let occ = if self.negate { shade } else { 1.0 - shade };
        match self.mode {
            MapMode::Trinary => self.trinary(occ),
            MapMode::Scale if alpha < 1.0 => OCCUPANCY_UNKNOWN,
            MapMode::Scale => {
                if self.occupied_thresh < occ {
                    OCCUPANCY_OCCUPIED
                } else if occ < self.free_thresh {
                    OCCUPANCY_FREE
                } else {
                    let t = (occ - self.free_thresh) / (self.occupied_thresh - self.free_thresh);
                    (t * 100.0).round_ties_even() as i8
                }
            }
            MapMode::Raw => {
                let v = (shade * 255.0).round();
                if (0.0..=100.0).contains(&v) {
                    v as i8
                } else {
                    OCCUPANCY_UNKNOWN
                }
            }
        }
    }

    fn trinary(&self, occ: f64) -> i8 {
        if self.occupied_thresh < occ {
            OCCUPANCY_OCCUPIED
        } else if occ < self.free_thresh {
            OCCUPANCY_FREE
        } else {
            OCCUPANCY_UNKNOWN
        }
    }

    /// The occupancy grid of `pixels` under this metadata.
    pub fn interpret(&self, pixels: &Pixels) -> OccupancyGrid {
        let (w, h) = (pixels.width, pixels.height);
        let mut data = vec![OCCUPANCY_UNKNOWN; w * h];
        // A grey image's value depends on its one sample: look it up.
        let table: Vec<i8> = if pixels.channels == 1 {
            (0..=pixels.max)
                .map(|v| {
                    let (shade, alpha) = pixels.shade_alpha([v, 0, 0, 0], self.mode);
                    self.value(shade, alpha)
                })
                .collect()
        } else {
            Vec::new()
        };
        for y in 0..h {
            let out = &mut data[(h - 1 - y) * w..(h - y) * w];
            for (x, cell) in out.iter_mut().enumerate() {
                let px = pixels.at(x, y);
                *cell = if pixels.channels == 1 {
                    table[usize::from(px[0])]
                } else {
                    let (shade, alpha) = pixels.shade_alpha(px, self.mode);
                    self.value(shade, alpha)
                };
            }
        }
        let origin = [self.origin[0], self.origin[1]];
        OccupancyGrid::new(w, h, self.resolution, origin, data)
            .expect("decoded images are non-empty and values lie in -1..=100")
    }
}

/// A decoded image: up to four channels of `max`-scaled samples, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Pixels {
    width: usize,
    height: usize,
    /// Channels per pixel: 1 grey, 2 grey and alpha, 3 RGB, 4 RGBA.
    channels: usize,
    /// Largest sample value (255 for 8 bits).
    max: u16,
    samples: Vec<u16>,
}

impl Pixels {
    /// An image from its samples (row 0 at the top), `channels` per pixel (1 grey, 2 grey and
    /// alpha, 3 RGB, 4 RGBA), each at most `max`.
    pub fn new(
        width: usize,
        height: usize,
        channels: usize,
        max: u16,
        samples: Vec<u16>,
    ) -> Result<Self, RosMapProblem> {
        let bad = |what: String| Err(RosMapProblem::BadImage(what));
        if width == 0 || height == 0 {
            return bad(format!("{width} x {height} pixels"));
        }
        if !(1..=4).contains(&channels) || max == 0 {
            return bad(format!("{channels} channels of at most {max}"));
        }
        if samples.len() != width * height * channels {
            return bad(format!(
                "{} samples for {width} x {height} pixels of {channels} channels",
                samples.len()
            ));
        }
        if samples.iter().any(|&s| s > max) {
            return bad(format!("a sample above the maximum {max}"));
        }
        Ok(Pixels {
            width,
            height,
            channels,
            max,
            samples,
        })
    }

    /// Decodes a PGM (P2 or P5, 8 or 16 bits) or a PNG (any colour type, 8 or 16 bits).
    pub fn decode(bytes: &[u8]) -> Result<Self, RosMapProblem> {
        if bytes.starts_with(b"P5") || bytes.starts_with(b"P2") {
            decode_pgm(bytes)
        } else if bytes.starts_with(b"\x89PNG") {
            decode_png(bytes)
        } else {
            Err(RosMapProblem::UnsupportedImage(
                "neither a PGM (P2, P5) nor a PNG".into(),
            ))
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    fn at(&self, x: usize, y: usize) -> [u16; 4] {
        let k = (y * self.width + x) * self.channels;
        let mut px = [0; 4];
        px[..self.channels].copy_from_slice(&self.samples[k..k + self.channels]);
        px
    }

    /// Shade (mean of the colour channels, with the alpha channel averaged in for trinary
    /// maps, as map_server does) and alpha, both in `[0, 1]`.
    fn shade_alpha(&self, px: [u16; 4], mode: MapMode) -> (f64, f64) {
        let m = f64::from(self.max);
        let (colour, alpha): (&[u16], Option<u16>) = match self.channels {
            1 => (&px[..1], None),
            2 => (&px[..1], Some(px[1])),
            3 => (&px[..3], None),
            _ => (&px[..3], Some(px[3])),
        };
        // Grey stands for three equal colour channels.
        let mut sum: f64 = colour.iter().map(|&c| f64::from(c)).sum();
        let mut n = colour.len() as f64;
        if colour.len() == 1 {
            sum *= 3.0;
            n = 3.0;
        }
        if let (Some(a), MapMode::Trinary) = (alpha, mode) {
            sum += f64::from(a);
            n += 1.0;
        }
        (sum / n / m, alpha.map_or(1.0, |a| f64::from(a) / m))
    }
}

fn decode_pgm(bytes: &[u8]) -> Result<Pixels, RosMapProblem> {
    let bad = |what: &str| RosMapProblem::BadImage(format!("PGM: {what}"));
    let mut pos = 2;
    let mut header = [0usize; 3];
    for field in &mut header {
        // Whitespace and `#` comments separate the header's numbers.
        loop {
            match bytes.get(pos) {
                Some(b'#') => {
                    while bytes.get(pos).is_some_and(|&b| b != b'\n') {
                        pos += 1;
                    }
                }
                Some(b) if b.is_ascii_whitespace() => pos += 1,
                _ => break,
            }
        }
        let start = pos;
        while bytes.get(pos).is_some_and(u8::is_ascii_digit) {
            pos += 1;
        }
        *field = std::str::from_utf8(&bytes[start..pos])
            .ok()
            .and_then(|s| s.parse().ok())
            .ok_or_else(|| bad("a header that is not width, height and maximum"))?;
    }
    let [width, height, max] = header;
    if max == 0 || max > 65535 {
        return Err(bad("a maximum outside 1..=65535"));
    }
    let n = width
        .checked_mul(height)
        .ok_or_else(|| bad("too many pixels"))?;
    let samples: Vec<u16> = if bytes.starts_with(b"P5") {
        // One whitespace byte ends the header.
        let data = bytes.get(pos + 1..).unwrap_or(&[]);
        let size = if max < 256 { 1 } else { 2 };
        if data.len() < n * size {
            return Err(bad(&format!(
                "{} bytes of pixel data for {width} x {height} pixels",
                data.len()
            )));
        }
        if size == 1 {
            data[..n].iter().map(|&b| u16::from(b)).collect()
        } else {
            data[..2 * n]
                .chunks_exact(2)
                .map(|c| u16::from_be_bytes([c[0], c[1]]))
                .collect()
        }
    } else {
        let text = std::str::from_utf8(&bytes[pos..]).map_err(|_| bad("non-ASCII P2 data"))?;
        let values: Result<Vec<u16>, _> = text
            .split_ascii_whitespace()
            .take(n)
            .map(str::parse)
            .collect();
        let values = values.map_err(|_| bad("a P2 sample that is not a number"))?;
        if values.len() < n {
            return Err(bad(&format!(
                "{} samples for {width} x {height} pixels",
                values.len()
            )));
        }
        values
    };
    Pixels::new(width, height, 1, max as u16, samples)
}

fn decode_png(bytes: &[u8]) -> Result<Pixels, RosMapProblem> {
    let bad = |e: png::DecodingError| RosMapProblem::BadImage(format!("PNG: {e}"));
    let mut decoder = png::Decoder::new(bytes);
    // Palettes and transparency chunks expand to plain channels, 16-bit samples stay whole.
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().map_err(bad)?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).map_err(bad)?;
    let (colour, depth) = reader.output_color_type();
    let channels = colour.samples();
    let (width, height) = (info.width as usize, info.height as usize);
    let mut samples = Vec::with_capacity(width * height * channels);
    for row in buf.chunks_exact(info.line_size).take(height) {
        let row = &row[..width * channels * depth as usize / 8];
        match depth {
            png::BitDepth::Sixteen => samples.extend(
                row.chunks_exact(2)
                    .map(|c| u16::from_be_bytes([c[0], c[1]])),
            ),
            _ => samples.extend(row.iter().map(|&b| u16::from(b))),
        }
    }
    let max = if depth == png::BitDepth::Sixteen {
        u16::MAX
    } else {
        255
    };
    Pixels::new(width, height, channels, max, samples)
}

/// The part of a line before a `#` that is not inside quotes.
fn strip_comment(line: &str) -> &str {
    let mut quote = None;
    for (k, ch) in line.char_indices() {
        match (ch, quote) {
            ('"' | '\'', None) => quote = Some(ch),
            (c, Some(q)) if c == q => quote = None,
            ('#', None) => return &line[..k],
            _ => {}
        }
    }
    line
}

fn unquote(v: &str) -> &str {
    for q in ['"', '\''] {
        if let Some(inner) = v.strip_prefix(q).and_then(|s| s.strip_suffix(q)) {
            return inner;
        }
    }
    v
}

fn parse_list(v: &str) -> Option<Vec<f64>> {
    let inner = v.strip_prefix('[')?.strip_suffix(']')?;
    inner
        .split(',')
        .map(|s| s.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect()
}
