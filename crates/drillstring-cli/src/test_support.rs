//! Helpers shared by the binary's unit tests.

use std::path::PathBuf;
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
