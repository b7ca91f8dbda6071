//! Measured rig signals from MATLAB v5 `.mat` files and CSV files, with the variable/column →
//! signal mapping and the units of the rig case ([`DataSettings`]), converted to SI.
//!
//! Every problem with a file is bad input (exit code 2) and names the file, the signal and what
//! is wrong: a missing variable or column, a non-numeric or matrix-shaped variable, lengths that
//! differ from the time vector's, a time that does not increase, a NaN or infinite sample.

use crate::input::BadInput;
use anyhow::Result;
use drillstring::rig::{DataSettings, RigSignals, SignalMapping};
use matfile::{MatFile, NumericData};
use std::path::Path;

/// Reads the five signals of `data` from `path` (`.mat` or `.csv`, by extension).
pub fn read(path: &Path, data: &DataSettings) -> Result<RigSignals> {
    let shown = path.display();
    let bytes =
        std::fs::read(path).map_err(|e| BadInput(format!("cannot read data file {shown}: {e}")))?;
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let columns: Vec<(String, Signal)> = match ext.as_deref() {
        Some("mat") => {
            if let Some(cut) = mat_truncation(&bytes) {
                return Err(BadInput(format!(
                    "{shown}: the file is truncated ({} bytes): {cut}; copy it again",
                    bytes.len()
                ))
                .into());
            }
            mat_columns(&bytes).map_err(|e| BadInput(format!("{shown}: {e}")))?
        }
        Some("csv") => csv_columns(&bytes).map_err(|e| BadInput(format!("{shown}: {e}")))?,
        _ => {
            return Err(BadInput(format!(
                "data file {shown}: unknown format (expected a .mat or .csv file)"
            ))
            .into());
        }
    };
    let pick = |signal: &str, m: &SignalMapping| -> Result<Vec<f64>> {
        let found = m
            .names
            .iter()
            .find_map(|n| columns.iter().find(|(c, _)| c == n));
        let Some((name, signal_values)) = found else {
            let present: Vec<&str> = columns.iter().map(|(c, _)| c.as_str()).collect();
            return Err(BadInput(format!(
                "{shown}: no variable or column for {signal} (looked for {}; the file has {})",
                quoted(&m.names),
                present.join(", ")
            ))
            .into());
        };
        let values = signal_values
            .as_ref()
            .map_err(|e| BadInput(format!("{shown}: {signal} (`{name}`): {e}")))?;
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(BadInput(format!(
                "{shown}: {signal} (`{name}`) has a non-finite value ({}) at sample {i}",
                values[i]
            ))
            .into());
        }
        Ok(values.iter().map(|v| v * m.to_si).collect())
    };
    let signals = RigSignals {
        time: pick("time", &data.time)?,
        bit_speed: pick("bit speed", &data.bit_speed)?,
        top_speed: pick("top speed", &data.top_speed)?,
        torque_on_bit: pick("torque on bit", &data.torque_on_bit)?,
        weight_on_bit: pick("weight on bit", &data.weight_on_bit)?,
    };
    let n = signals.time.len();
    if n < 2 {
        return Err(BadInput(format!("{shown}: the time vector has {n} samples")).into());
    }
    for (what, len) in [
        ("bit speed", signals.bit_speed.len()),
        ("top speed", signals.top_speed.len()),
        ("torque on bit", signals.torque_on_bit.len()),
        ("weight on bit", signals.weight_on_bit.len()),
    ] {
        if len != n {
            return Err(BadInput(format!(
                "{shown}: {what} has {len} samples but time has {n}"
            ))
            .into());
        }
    }
    if let Some(i) = (1..n).find(|&i| signals.time[i] <= signals.time[i - 1]) {
        return Err(BadInput(format!(
            "{shown}: time is not increasing at sample {i} ({} s after {} s)",
            signals.time[i],
            signals.time[i - 1]
        ))
        .into());
    }
    Ok(signals)
}

/// A variable or column: its numbers, or why it cannot be a signal (reported only if a mapping
/// names it).
type Signal = Result<Vec<f64>, String>;

fn quoted(names: &[String]) -> String {
    names
        .iter()
        .map(|n| format!("`{n}`"))
        .collect::<Vec<_>>()
        .join(" or ")
}

/// Every real numeric vector of a `.mat` file as f64, by variable name.
fn mat_columns(bytes: &[u8]) -> Result<Vec<(String, Signal)>, String> {
    let file =
        MatFile::parse(bytes).map_err(|e| format!("not a readable MATLAB v5 .mat file ({e})"))?;
    let mut out = Vec::new();
    for array in file.arrays() {
        let size = array.size();
        if size.iter().filter(|&&d| d > 1).count() > 1 {
            let shape: Vec<String> = size.iter().map(usize::to_string).collect();
            let matrix = format!("is a {} matrix, not a vector", shape.join(" × "));
            out.push((array.name().to_string(), Err(matrix)));
            continue;
        }
        let values: Vec<f64> = match array.data() {
            NumericData::Double { real, .. } => real.clone(),
            NumericData::Single { real, .. } => real.iter().map(|&v| f64::from(v)).collect(),
            NumericData::Int8 { real, .. } => real.iter().map(|&v| f64::from(v)).collect(),
            NumericData::UInt8 { real, .. } => real.iter().map(|&v| f64::from(v)).collect(),
            NumericData::Int16 { real, .. } => real.iter().map(|&v| f64::from(v)).collect(),
            NumericData::UInt16 { real, .. } => real.iter().map(|&v| f64::from(v)).collect(),
            NumericData::Int32 { real, .. } => real.iter().map(|&v| f64::from(v)).collect(),
            NumericData::UInt32 { real, .. } => real.iter().map(|&v| f64::from(v)).collect(),
            NumericData::Int64 { real, .. } => real.iter().map(|&v| v as f64).collect(),
            NumericData::UInt64 { real, .. } => real.iter().map(|&v| v as f64).collect(),
        };
        out.push((array.name().to_string(), Ok(values)));
    }
    Ok(out)
}

/// The columns of a CSV file with one header line (RFC 4180: fields may be quoted, a quoted
/// field may hold commas; spaces around fields are ignored).
fn csv_columns(bytes: &[u8]) -> Result<Vec<(String, Signal)>, String> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(bytes);
    let header = reader
        .headers()
        .map_err(|e| format!("the header line cannot be read ({e})"))?
        .clone();
    if header.is_empty() {
        return Err("the file is empty".into());
    }
    let mut columns: Vec<(String, Signal)> = header
        .iter()
        .map(|h| (h.to_string(), Ok(Vec::new())))
        .collect();
    for record in reader.records() {
        let record = record.map_err(|e| format!("not a readable CSV file ({e})"))?;
        let line = record.position().map_or(0, csv::Position::line);
        if record.iter().all(str::is_empty) {
            continue;
        }
        if record.len() > columns.len() {
            return Err(format!(
                "line {line}: more values than the {} header columns",
                columns.len()
            ));
        }
        for (k, (name, column)) in columns.iter_mut().enumerate() {
            let field = record
                .get(k)
                .ok_or_else(|| format!("line {line}: no value in column `{name}`"))?;
            // A column of text is an error only if a signal is read from it.
            if let Ok(values) = column {
                match field.parse::<f64>() {
                    Ok(v) => values.push(v),
                    Err(_) => *column = Err(format!("line {line}: `{field}` is not a number")),
                }
            }
        }
    }
    Ok(columns)
}

/// Where a MATLAB v5 file is cut short: walking its top-level data elements (each an 8-byte
/// tag of type and size, then the data, uncompressed ones padded to 8 bytes), the first whose
/// declared size runs past the end of the file. `None` for a complete file or one too short to
/// have a header.
fn mat_truncation(bytes: &[u8]) -> Option<String> {
    const HEADER: usize = 128;
    const COMPRESSED: u32 = 15;
    let endian = bytes.get(126..128)?;
    let word = |at: usize| -> Option<u32> {
        let b: [u8; 4] = bytes.get(at..at + 4)?.try_into().ok()?;
        Some(if endian == b"IM" {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    };
    let mut at = HEADER;
    while at < bytes.len() {
        let (Some(kind), Some(size)) = (word(at), word(at + 4)) else {
            return Some(format!(
                "the data element at byte {at} has an incomplete tag ({} of 8 bytes)",
                bytes.len() - at
            ));
        };
        // A small element keeps its size in the upper half of the first word, its data in
        // the second.
        let (kind, size, data) = if kind >> 16 != 0 {
            (kind & 0xffff, 0, 0)
        } else {
            (kind, size as usize, 8)
        };
        let end = at + data + size;
        if end > bytes.len() {
            return Some(format!(
                "the data element at byte {at} declares {size} bytes but only {} remain",
                bytes.len() - at - data
            ));
        }
        at = if kind == COMPRESSED || data == 0 {
            end.max(at + 8)
        } else {
            end.div_ceil(8) * 8
        };
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use drillstring::rig::RigCase;
    use std::path::PathBuf;

    /// Run 175, shipped with the repository in `data/lavi-rig-175/`.
    fn run_175() -> PathBuf {
        let mat = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../data/lavi-rig-175/175_completo_1.mat");
        assert!(
            mat.is_file(),
            "run 175 is part of the repository: {} is missing",
            mat.display()
        );
        mat
    }

    #[test]
    fn mat_and_csv_of_run_175_import_identically() {
        let data = RigCase::default().data;
        let mat = read(&run_175(), &data).unwrap();
        assert_eq!(mat.time.len(), 59_000);
        // The same signals as a CSV with 6 significant digits, in the measured units.
        let rpm = 30.0 / std::f64::consts::PI;
        let mut text =
            String::from("time_s,bit_speed_rpm,top_speed_rpm,torque_on_bit_n_m,weight_on_bit_n\n");
        for i in 0..mat.time.len() {
            text.push_str(&format!(
                "{:.6e},{:.5e},{:.5e},{:.5e},{:.5e}\n",
                mat.time[i],
                mat.bit_speed[i] * rpm,
                mat.top_speed[i] * rpm,
                mat.torque_on_bit[i],
                mat.weight_on_bit[i]
            ));
        }
        let csv = read(&write("run_175.csv", &text), &data).unwrap();
        for (a, b, what) in [
            (&mat.time, &csv.time, "time"),
            (&mat.bit_speed, &csv.bit_speed, "bit speed"),
            (&mat.top_speed, &csv.top_speed, "top speed"),
            (&mat.torque_on_bit, &csv.torque_on_bit, "torque on bit"),
            (&mat.weight_on_bit, &csv.weight_on_bit, "weight on bit"),
        ] {
            assert_eq!(a.len(), b.len(), "{what}");
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                assert!(
                    (x - y).abs() <= 5e-6 * x.abs().max(1e-3),
                    "{what}[{i}]: {x} vs {y}"
                );
            }
        }
        // Units: RPM → rad/s; the first sample of run 175 reads 148.158 RPM.
        assert!((mat.bit_speed[0] - 148.158 * std::f64::consts::PI / 30.0).abs() < 1e-3);
    }

    fn write(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("drillstring-measured-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn bad_files_say_what_is_wrong() {
        let data = RigCase::default().data;
        let header = "time_s,bit_speed_rpm,top_speed_rpm,torque_on_bit_n_m,weight_on_bit_n\n";
        let err = |name: &str, body: &str| {
            let p = write(name, &format!("{header}{body}"));
            let e = read(&p, &data).unwrap_err();
            assert!(e.is::<BadInput>());
            e.to_string()
        };
        let e = err("nan.csv", "0,1,1,1,1\n0.001,NaN,1,1,1\n");
        assert!(
            e.contains("bit speed") && e.contains("non-finite") && e.contains("sample 1"),
            "{e}"
        );
        let e = err("back.csv", "0,1,1,1,1\n0.002,1,1,1,1\n0.001,1,1,1,1\n");
        assert!(e.contains("time is not increasing at sample 2"), "{e}");
        let e = err("short.csv", "0,1,1,1,1\n0.001,1,1,1\n");
        assert!(e.contains("line 3") && e.contains("weight_on_bit_n"), "{e}");
        let p = write("missing.csv", "time_s,bit_speed_rpm\n0,1\n0.001,2\n");
        let e = read(&p, &data).unwrap_err().to_string();
        assert!(
            e.contains("top speed") && e.contains("top_speed_rpm"),
            "{e}"
        );
        let p = write("x.mat", "not a mat file");
        let e = read(&p, &data).unwrap_err().to_string();
        assert!(e.contains("MATLAB"), "{e}");
    }

    #[test]
    fn a_truncated_mat_file_is_said_to_be_truncated() {
        let data = RigCase::default().data;
        let whole = std::fs::read(run_175()).unwrap();
        assert_eq!(mat_truncation(&whole), None);
        for keep in [1_000_000, whole.len() - 1, 130] {
            let p = write("cut.mat", "");
            std::fs::write(&p, &whole[..keep]).unwrap();
            let e = read(&p, &data).unwrap_err();
            assert!(e.is::<BadInput>());
            assert!(e.to_string().contains("truncated"), "{keep} bytes: {e}");
        }
    }

    #[test]
    fn quoted_csv_fields_are_read() {
        let data = RigCase::default().data;
        let p = write(
            "quoted.csv",
            "\"time_s\",\"bit_speed_rpm\",\"top_speed_rpm\",\"torque_on_bit_n_m\",\"weight_on_bit_n\",\"note, free text\"\n\
             0,\"100\",100,1.5,20,\"start, steady\"\n\
             0.001, 101 ,100,1.5,20,\"\"\n",
        );
        let s = read(&p, &data).expect("quoted fields");
        assert_eq!(s.time, vec![0.0, 0.001]);
        assert!((s.bit_speed[1] - 101.0 * std::f64::consts::PI / 30.0).abs() < 1e-12);
    }
}
