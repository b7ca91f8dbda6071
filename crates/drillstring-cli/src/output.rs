//! Output folders (`--out DIR`) and the files in them.
//!
//! A folder is checked before a command computes anything ([`OutputDir::prepare`]): it must be
//! a folder (or creatable), and it belongs to one command, recorded in a hidden marker file with
//! the files that command wrote. A folder written by another command is refused (exit code 2)
//! unless `--force`, which removes that command's files first; a folder with files drillstring
//! did not write is always refused. Temporary files left by processes that no longer run (a
//! kill during the write phase) are removed.
//!
//! A command writes its files into a staging folder inside DIR ([`OutputDir::stage`]) and, once
//! all of them exist, replaces the previous run's files by the new ones with `summary.json`
//! last ([`Staging::commit`]), so DIR never holds a mix of two runs, and a run that fails while
//! writing leaves the previous complete output untouched. Every single file is written
//! atomically (temporary file, then rename; see [`crate::table::atomic_write`]).

use crate::input::BadInput;
use crate::table::atomic_write;
use anyhow::{Context, Result};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The hidden file naming the command that owns a folder and the files it wrote.
const MARKER: &str = ".drillstring-output.json";
/// The file whose presence with `"status": "complete"` marks a complete output.
pub const SUMMARY: &str = "summary.json";
/// Files by which a folder written before markers existed is recognized as drillstring's.
const LEGACY_OUTPUTS: [&str; 2] = [SUMMARY, "run.json"];

/// What the marker records.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
struct Marker {
    /// The command that writes the folder, e.g. "simulate".
    command: String,
    /// The entries (files and folders) of the folder that command wrote.
    files: BTreeSet<String>,
}

/// An output folder claimed by one command.
#[derive(Debug)]
pub struct OutputDir {
    path: PathBuf,
    command: &'static str,
}

impl OutputDir {
    /// Checks and claims `path` for `command` before anything is computed: see the module
    /// documentation. `force` clears a folder another command wrote.
    pub fn prepare(path: &Path, command: &'static str, force: bool) -> Result<OutputDir> {
        let shown = path.display();
        if path.exists() && !path.is_dir() {
            return Err(BadInput(format!("--out {shown}: exists and is not a folder")).into());
        }
        std::fs::create_dir_all(path)
            .map_err(|e| BadInput(format!("--out {shown}: cannot create the folder ({e})")))?;
        remove_stale_temporaries(path)?;
        let dir = OutputDir {
            path: path.to_path_buf(),
            command,
        };
        match dir.marker()? {
            Some(m) if m.command == command => return Ok(dir),
            Some(m) if force => {
                for name in &m.files {
                    remove_entry(&path.join(name))?;
                }
            }
            Some(m) => {
                return Err(BadInput(format!(
                    "--out {shown} holds the output of `drillstring {}`; choose another folder, \
                     or add --force to remove those files first",
                    m.command
                ))
                .into());
            }
            None => {
                let entries = visible_entries(path)?;
                let legacy = LEGACY_OUTPUTS.iter().any(|f| entries.contains(*f));
                match (entries.is_empty(), legacy, force) {
                    (true, _, _) => {}
                    (false, true, true) => {
                        for name in &entries {
                            remove_entry(&path.join(name))?;
                        }
                    }
                    (false, true, false) => {
                        return Err(BadInput(format!(
                            "--out {shown} holds the output of an earlier drillstring run; \
                             choose another folder, or add --force to remove it first"
                        ))
                        .into());
                    }
                    (false, false, _) => {
                        return Err(BadInput(format!(
                            "--out {shown} holds files drillstring did not write ({}); choose \
                             an empty or new folder",
                            entries
                                .iter()
                                .take(3)
                                .cloned()
                                .collect::<Vec<_>>()
                                .join(", ")
                        ))
                        .into());
                    }
                }
            }
        }
        dir.write_marker(&BTreeSet::new())?;
        Ok(dir)
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// `name` inside the folder.
    pub fn join(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// A sub-folder claimed by `command` (a study folder of the `run` report).
    pub fn sub(&self, name: &str, command: &'static str) -> Result<OutputDir> {
        OutputDir::prepare(&self.path.join(name), command, false)
    }

    fn marker(&self) -> Result<Option<Marker>> {
        let path = self.path.join(MARKER);
        let Ok(text) = std::fs::read_to_string(&path) else {
            return Ok(None);
        };
        let marker: Marker = serde_json::from_str(&text).map_err(|e| {
            BadInput(format!(
                "{} is not a drillstring marker ({e}); remove it or choose another folder",
                path.display()
            ))
        })?;
        // `--force` removes the entries a marker lists: each must name an entry of this folder,
        // never a path that leads out of it.
        let mut names = marker.files.iter().map(|name| (name, Path::new(name)));
        if let Some((name, _)) = names.find(|(_, p)| {
            let mut parts = p.components();
            !matches!(
                (parts.next(), parts.next()),
                (Some(std::path::Component::Normal(_)), None)
            )
        }) {
            return Err(BadInput(format!(
                "{} lists \"{name}\", which is not an entry of the folder; remove the marker or \
                 choose another folder",
                path.display()
            ))
            .into());
        }
        Ok(Some(marker))
    }

    fn write_marker(&self, files: &BTreeSet<String>) -> Result<()> {
        write_json(
            &self.path.join(MARKER),
            &Marker {
                command: self.command.to_string(),
                files: files.clone(),
            },
        )
    }

    /// Records every visible entry of the folder as this command's, for commands that write
    /// in place (the resumable map and sweep, the run report): call it before writing
    /// `summary.json`, which it includes.
    pub fn claim_contents(&self) -> Result<()> {
        let mut files = visible_entries(&self.path)?;
        files.insert(SUMMARY.to_string());
        self.write_marker(&files)
    }

    /// Removes the files this command wrote into the folder before (a previous report that a
    /// new one replaces).
    pub fn clear(&self) -> Result<()> {
        for name in self.marker()?.map(|m| m.files).unwrap_or_default() {
            remove_entry(&self.path.join(name))?;
        }
        self.write_marker(&BTreeSet::new())
    }

    /// Removes a previous `summary.json`, so that the folder does not look complete while a
    /// command writes in place.
    pub fn retract_summary(&self) -> Result<()> {
        remove_entry(&self.path.join(SUMMARY))
    }

    /// A new staging folder for this run's files.
    pub fn stage(&self) -> Result<Staging<'_>> {
        let dir = self.path.join(format!(".staging-{}", std::process::id()));
        remove_entry(&dir)?;
        std::fs::create_dir(&dir)
            .with_context(|| format!("cannot create staging folder {}", dir.display()))?;
        Ok(Staging {
            output: self,
            dir,
            committed: false,
        })
    }
}

/// A staging folder: this run's files until [`Staging::commit`] moves them in. Dropped without
/// a commit (an error while writing), it is removed and the output folder is unchanged.
#[derive(Debug)]
pub struct Staging<'a> {
    output: &'a OutputDir,
    dir: PathBuf,
    committed: bool,
}

impl Staging<'_> {
    /// The folder to write into.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// `name` inside the staging folder.
    pub fn join(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// Replaces the previous run's files by the staged ones: the previous `summary.json` goes
    /// first, the new one comes last.
    pub fn commit(mut self) -> Result<()> {
        let target = &self.output.path;
        let new = visible_entries(&self.dir)?;
        let old = self.output.marker()?.map(|m| m.files).unwrap_or_default();
        remove_entry(&target.join(SUMMARY))?;
        for name in old.iter().filter(|n| !new.contains(*n)) {
            remove_entry(&target.join(name))?;
        }
        for name in new.iter().filter(|n| *n != SUMMARY) {
            let to = target.join(name);
            remove_entry(&to)?;
            std::fs::rename(self.dir.join(name), &to)
                .with_context(|| format!("cannot move {name} into {}", target.display()))?;
        }
        self.output.write_marker(&new)?;
        if new.contains(SUMMARY) {
            std::fs::rename(self.dir.join(SUMMARY), target.join(SUMMARY))
                .with_context(|| format!("cannot move {SUMMARY} into {}", target.display()))?;
        }
        self.committed = true;
        remove_entry(&self.dir)
    }
}

impl Drop for Staging<'_> {
    fn drop(&mut self) {
        if !self.committed {
            // The error that stopped the run is what the user needs; a staging folder that
            // cannot be removed now is removed as stale by the next run into this folder.
            let _ = remove_entry(&self.dir);
        }
    }
}

/// The names of a folder's entries that are not hidden (marker, temporaries, staging).
fn visible_entries(dir: &Path) -> Result<BTreeSet<String>> {
    let mut names = BTreeSet::new();
    for entry in
        std::fs::read_dir(dir).with_context(|| format!("cannot read folder {}", dir.display()))?
    {
        let name = entry?.file_name().to_string_lossy().into_owned();
        if !name.starts_with('.') {
            names.insert(name);
        }
    }
    Ok(names)
}

/// Removes a file or a folder with its contents; nothing to do if it does not exist.
fn remove_entry(path: &Path) -> Result<()> {
    let result = match std::fs::symlink_metadata(path) {
        Err(_) => return Ok(()),
        Ok(m) if m.is_dir() => std::fs::remove_dir_all(path),
        Ok(_) => std::fs::remove_file(path),
    };
    result.with_context(|| format!("cannot remove {}", path.display()))
}

/// The process id in the name of a temporary file (`.name.tmp-PID`) or staging folder
/// (`.staging-PID`).
fn temporary_owner(name: &str) -> Option<u32> {
    let pid = if let Some(rest) = name.strip_prefix(".staging-") {
        rest
    } else if name.starts_with('.') {
        name.rsplit_once(".tmp-")?.1
    } else {
        return None;
    };
    pid.parse().ok()
}

/// Whether process `pid` is running. Without a way to tell (no `/proc`), every process counts
/// as running, so another process's temporaries are never removed.
fn process_alive(pid: u32) -> bool {
    let proc = Path::new("/proc");
    pid == std::process::id() || !proc.is_dir() || proc.join(pid.to_string()).exists()
}

/// Removes temporaries of processes that no longer run, in `dir` and below.
fn remove_stale_temporaries(dir: &Path) -> Result<()> {
    for entry in
        std::fs::read_dir(dir).with_context(|| format!("cannot read folder {}", dir.display()))?
    {
        let entry = entry?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let path = entry.path();
        match temporary_owner(&name) {
            Some(pid) if !process_alive(pid) => remove_entry(&path)?,
            Some(_) => {}
            None if entry.file_type()?.is_dir() => remove_stale_temporaries(&path)?,
            None => {}
        }
    }
    Ok(())
}

/// Writes a value as pretty JSON, atomically.
pub fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let mut text = serde_json::to_string_pretty(value)?;
    text.push('\n');
    atomic_write(path, text.as_bytes()).with_context(|| format!("cannot write {}", path.display()))
}

/// Prints a value as pretty JSON on stdout.
pub fn print_json<T: serde::Serialize>(value: &T) -> Result<()> {
    println!("{}", serde_json::to_string_pretty(value)?);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::temp_dir;

    /// A process id that no running process has (above Linux's largest, 2²²).
    const DEAD_PID: u32 = 2_000_000_000;

    fn staged_run(dir: &OutputDir, files: &[&str]) {
        let staging = dir.stage().expect("stage");
        for f in files {
            std::fs::write(staging.join(f), f).expect("write");
        }
        staging.commit().expect("commit");
    }

    #[test]
    fn a_rerun_replaces_the_previous_files_and_keeps_others() {
        let root = temp_dir("out-rerun");
        let dir = OutputDir::prepare(&root, "simulate", false).expect("new folder");
        staged_run(&dir, &["a.svg", "old.svg", SUMMARY]);
        let dir = OutputDir::prepare(&root, "simulate", false).expect("same command");
        staged_run(&dir, &["a.svg", SUMMARY]);
        assert_eq!(
            visible_entries(&root).expect("list"),
            BTreeSet::from(["a.svg".to_string(), SUMMARY.to_string()])
        );
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn another_commands_folder_is_refused_unless_forced() {
        let root = temp_dir("out-owner");
        let modes = OutputDir::prepare(&root, "modes", false).expect("new folder");
        staged_run(&modes, &["mode_shapes.parquet", SUMMARY]);
        let err = OutputDir::prepare(&root, "simulate", false).expect_err("owned by modes");
        assert!(crate::input::is_bad_input(&err));
        let text = err.to_string();
        assert!(
            text.contains("drillstring modes") && text.contains("--force"),
            "{text}"
        );
        OutputDir::prepare(&root, "simulate", true).expect("forced");
        assert!(visible_entries(&root).expect("list").is_empty());
        std::fs::write(root.join("notes.txt"), "mine").expect("user file");
        let marker = root.join(MARKER);
        std::fs::remove_file(&marker).expect("unmark");
        let err = OutputDir::prepare(&root, "simulate", true).expect_err("not drillstring's");
        assert!(err.to_string().contains("notes.txt"), "{err}");
        // A marker that lists a path out of the folder is refused, and nothing is removed.
        let outside = temp_dir("out-outside");
        std::fs::write(outside.join("keep.txt"), "keep").expect("outside file");
        for name in [
            outside.join("keep.txt").display().to_string(),
            "../out-outside/keep.txt".to_string(),
            "a/../../keep.txt".to_string(),
            "..".to_string(),
        ] {
            let listed = serde_json::json!({"command": "modes", "files": [name]});
            std::fs::write(&marker, listed.to_string()).expect("marker");
            let err = OutputDir::prepare(&root, "simulate", true).expect_err("outside");
            assert!(crate::input::is_bad_input(&err), "{err}");
            assert!(
                err.to_string().contains("not an entry of the folder"),
                "{err}"
            );
        }
        assert!(outside.join("keep.txt").exists());
        let _ = std::fs::remove_dir_all(&outside);
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn temporaries_of_dead_processes_are_removed_and_live_ones_kept() {
        let root = temp_dir("out-stale");
        let stale = root.join(format!(".summary.json.tmp-{DEAD_PID}"));
        let live = root.join(format!(".summary.json.tmp-{}", std::process::id()));
        let stale_dir = root.join(format!(".staging-{DEAD_PID}"));
        std::fs::write(&stale, "x").expect("stale");
        std::fs::write(&live, "x").expect("live");
        std::fs::create_dir(&stale_dir).expect("stale staging");
        OutputDir::prepare(&root, "mc", false).expect("only temporaries: empty");
        assert!(!stale.exists() && !stale_dir.exists());
        assert!(live.exists());
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn a_failed_write_leaves_the_previous_output() {
        let root = temp_dir("out-failed");
        let dir = OutputDir::prepare(&root, "mc", false).expect("folder");
        staged_run(&dir, &["envelopes.parquet", SUMMARY]);
        {
            let staging = dir.stage().expect("stage");
            std::fs::write(staging.join("envelopes.parquet"), "half").expect("write");
            // Dropped without a commit: the run failed.
        }
        assert_eq!(
            std::fs::read_to_string(root.join("envelopes.parquet")).expect("kept"),
            "envelopes.parquet"
        );
        assert!(root.join(SUMMARY).exists());
        assert_eq!(std::fs::read_dir(&root).expect("list").count(), 3);
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn a_file_is_not_an_output_folder() {
        let root = temp_dir("out-file");
        let file = root.join("f");
        std::fs::write(&file, "x").expect("file");
        let err = OutputDir::prepare(&file, "mc", false).expect_err("a file");
        assert!(crate::input::is_bad_input(&err));
        let _ = std::fs::remove_dir_all(&root);
    }
}
