//! Helpers shared by the binary's unit tests.

use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// A new, empty folder under the system's temporary directory, unique per process and call.
pub fn temp_dir(tag: &str) -> PathBuf {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let dir =
        std::env::temp_dir().join(format!("drillstring-{tag}-{}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("create test directory");
    dir
}

/// Every stem has a PNG and an SVG of more than a blank canvas, and the SVG holds `label`.
pub fn assert_figures(dir: &Path, stems: &[(&str, &str)]) {
    for (stem, label) in stems {
        let png = std::fs::read(dir.join(format!("{stem}.png"))).expect("PNG written");
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{stem}.png");
        assert!(png.len() > 20_000, "{stem}.png is only {} bytes", png.len());
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).expect("SVG written");
        assert!(svg.len() > 5_000, "{stem}.svg is only {} bytes", svg.len());
        assert!(svg.contains(label), "{stem}.svg lacks {label:?}");
    }
}

/// A numeric column of a Parquet file (integers widened to f64).
pub fn parquet_column(path: &Path, name: &str) -> Vec<f64> {
    use parquet::file::reader::{FileReader, SerializedFileReader};
    use parquet::record::Field;
    let file = std::fs::File::open(path).expect("open parquet");
    let reader = SerializedFileReader::new(file).expect("parquet reader");
    reader
        .get_row_iter(None)
        .expect("rows")
        .map(|row| {
            let row = row.expect("row");
            let (_, field) = row
                .get_column_iter()
                .find(|(n, _)| n.as_str() == name)
                .unwrap_or_else(|| panic!("{} has no column {name}", path.display()));
            match field {
                Field::Double(v) => *v,
                Field::Long(v) => *v as f64,
                other => panic!("column {name} is not numeric: {other:?}"),
            }
        })
        .collect()
}
