//! Named columns of results: the tables a command writes (timeseries, per-sample results,
//! envelopes) and the Python package hands to numpy, defined once here so both carry the same
//! names and numbers. Plain data; file formats belong to the callers.

/// The values of one column.
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    /// 64-bit floats.
    F64(Vec<f64>),
    /// 64-bit signed integers.
    I64(Vec<i64>),
    /// UTF-8 strings.
    Str(Vec<String>),
    /// Booleans.
    Bool(Vec<bool>),
}

impl Column {
    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            Column::F64(v) => v.len(),
            Column::I64(v) => v.len(),
            Column::Str(v) => v.len(),
            Column::Bool(v) => v.len(),
        }
    }

    /// True if the column holds no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Columns in their table order, each named with its SI unit (`t_s`, `bit_speed_rad_s`, …).
pub type Columns = Vec<(String, Column)>;
