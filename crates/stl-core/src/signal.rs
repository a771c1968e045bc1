//! Discrete multi-component signals.

use serde::{Deserialize, Serialize};

use crate::error::StlError;

/// A discrete signal: named components sampled at steps `0..len`, stored column by column.
///
/// Every value is finite and every column has the same, non-zero length; [`Signal::new`] checks.
///
/// ```
/// use stl_core::Signal;
/// let s = Signal::new(vec!["x".into(), "y".into()], vec![vec![0.0, 1.0], vec![2.0, 3.0]]).unwrap();
/// assert_eq!(s.len(), 2);
/// assert_eq!(s.column("y").unwrap(), &[2.0, 3.0]);
/// assert!(Signal::new(vec!["x".into()], vec![vec![f64::NAN]]).is_err());
/// ```
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawSignal", into = "RawSignal")]
pub struct Signal {
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
}

#[derive(Serialize, Deserialize)]
struct RawSignal {
    names: Vec<String>,
    columns: Vec<Vec<f64>>,
}

impl TryFrom<RawSignal> for Signal {
    type Error = StlError;
    fn try_from(r: RawSignal) -> Result<Self, StlError> {
        Signal::new(r.names, r.columns)
    }
}

impl From<Signal> for RawSignal {
    fn from(s: Signal) -> Self {
        RawSignal {
            names: s.names,
            columns: s.columns,
        }
    }
}

impl Signal {
    /// A signal from one column per component.
    pub fn new(names: Vec<String>, columns: Vec<Vec<f64>>) -> Result<Self, StlError> {
        if names.len() != columns.len() {
            return Err(StlError::MalformedSignal(format!(
                "{} names for {} columns",
                names.len(),
                columns.len()
            )));
        }
        if names.is_empty() {
            return Err(StlError::MalformedSignal("no components".into()));
        }
        for (k, n) in names.iter().enumerate() {
            if names[..k].contains(n) {
                return Err(StlError::MalformedSignal(format!(
                    "component `{n}` appears twice"
                )));
            }
        }
        let len = columns[0].len();
        if len == 0 {
            return Err(StlError::MalformedSignal("no samples".into()));
        }
        for (name, col) in names.iter().zip(&columns) {
            if col.len() != len {
                return Err(StlError::MalformedSignal(format!(
                    "component `{name}` has {} samples, `{}` has {len}",
                    col.len(),
                    names[0]
                )));
            }
            if let Some(index) = col.iter().position(|v| !v.is_finite()) {
                return Err(StlError::NonFiniteSample {
                    component: name.clone(),
                    index,
                    value: col[index],
                });
            }
        }
        Ok(Signal { names, columns })
    }

    /// A signal from rows of samples, one value per name in each row.
    pub fn from_rows(names: Vec<String>, rows: &[Vec<f64>]) -> Result<Self, StlError> {
        let mut columns = vec![Vec::with_capacity(rows.len()); names.len()];
        for (t, row) in rows.iter().enumerate() {
            if row.len() != names.len() {
                return Err(StlError::MalformedSignal(format!(
                    "row {t} has {} values for {} components",
                    row.len(),
                    names.len()
                )));
            }
            for (c, v) in row.iter().enumerate() {
                columns[c].push(*v);
            }
        }
        Signal::new(names, columns)
    }

    /// A planar trajectory as a signal with components `x` and `y`.
    pub fn from_xy(points: &[[f64; 2]]) -> Result<Self, StlError> {
        let xs = points.iter().map(|p| p[0]).collect();
        let ys = points.iter().map(|p| p[1]).collect();
        Signal::new(vec!["x".into(), "y".into()], vec![xs, ys])
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.columns[0].len()
    }

    /// Always `false`: a signal has at least one sample.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The component names.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The samples of one component, if the signal has it.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|k| self.columns[k].as_slice())
    }

    /// The samples of one component, or the typed error naming what the signal has.
    pub fn require(&self, name: &str) -> Result<&[f64], StlError> {
        self.column(name).ok_or_else(|| StlError::MissingComponent {
            name: name.to_string(),
            available: self.names.join(", "),
        })
    }
}
