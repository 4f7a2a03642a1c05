//! Whole output sets: the files a command writes into `--out` appear
//! together, or not at all.
//!
//! A command writes its files into a staging directory beside `--out`
//! ([`OutputSet::dir`]), then [`OutputSet::commit`] lists them in
//! `outputs.json` and puts the staging directory in the place of `--out`
//! with one atomic exchange of the two directory entries (Linux
//! `renameat2(RENAME_EXCHANGE)`), and only then deletes the old set. Killed
//! at any point, a command leaves at `--out` either the old set, whole, or
//! the new one, whole (and at worst a stale staging directory beside it,
//! which the next run removes).
//!
//! Because the whole directory is replaced, `--out` must be absent, empty,
//! or a set spreadcam wrote before (it holds `outputs.json`): a directory of
//! the user's own files is refused, never emptied.
//!
//! A sweep is the one command whose `--out` is also a journal: its case
//! records are written straight into `DIR/cases` as the cases finish (each
//! whole), so that an interrupted sweep resumes. Its summary set is then
//! replaced whole like any other: [`OutputSet::begin_journal`] accepts a
//! directory holding the journal's marker (`manifest.json`), the command
//! hard-links every record into the staging directory ([`OutputSet::link`])
//! beside the new summary files, and [`OutputSet::commit`] exchanges the
//! two. Between a sweep's first finished case and its commit, `DIR` holds
//! more records than its `outputs.json` lists (or no listing yet): those
//! are the journal of the run under way.
//!
//! Test-only: `SPREADCAM_FAIL_AFTER_FILES=N` makes [`OutputSet::write`] and
//! [`OutputSet::link`] fail once N files are staged, so the end-to-end tests
//! can crash a command midway and see the old set survive.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::{Deserialize, Serialize};

/// The listing written last into every output set.
pub const LISTING: &str = "outputs.json";

/// `outputs.json`: what the set holds, and an identifier of its content.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Listing {
    pub tool: String,
    pub command: String,
    /// FNV-1a of every file's path and bytes, in path order: the same
    /// content always has the same id, and two sets with one file
    /// different do not.
    pub run_id: String,
    /// Every file of the set (this listing aside), relative paths, sorted.
    pub files: Vec<String>,
}

/// A set being written.
#[derive(Debug)]
pub struct OutputSet {
    target: PathBuf,
    staging: PathBuf,
    command: String,
    committed: bool,
    /// Files staged through [`OutputSet::write`] and [`OutputSet::link`].
    staged: usize,
    /// `SPREADCAM_FAIL_AFTER_FILES` (test-only failure injection).
    fail_after: Option<usize>,
}

/// The test-only variable that makes a command fail after N staged files.
pub const FAIL_AFTER_VAR: &str = "SPREADCAM_FAIL_AFTER_FILES";

fn staging_prefix(target: &Path) -> String {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    format!(".{name}.staging-")
}

/// The directory a file lies in (`.` for a bare file name, whose
/// `parent()` is the empty path).
pub fn parent_of(target: &Path) -> PathBuf {
    match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

impl OutputSet {
    /// Prepares to replace `target` with a new set written by `command`.
    /// Fails before any work is done when `target` holds foreign files or
    /// its parent cannot be written.
    pub fn begin(target: &Path, command: &str) -> Result<OutputSet> {
        Self::begin_with(target, command, None)
    }

    /// As [`OutputSet::begin`], for a command whose `target` is also its
    /// journal: a directory holding `marker` is accepted as ours (the
    /// caller has checked that the journal is its own).
    pub fn begin_journal(target: &Path, command: &str, marker: &str) -> Result<OutputSet> {
        Self::begin_with(target, command, Some(marker))
    }

    fn begin_with(target: &Path, command: &str, marker: Option<&str>) -> Result<OutputSet> {
        check_replaceable(target, marker)?;
        let parent = parent_of(target);
        std::fs::create_dir_all(&parent).with_context(|| {
            format!("--out {}: creating {}", target.display(), parent.display())
        })?;
        remove_stale_staging(target, &parent);
        let staging = parent.join(format!("{}{}", staging_prefix(target), std::process::id()));
        if staging.exists() {
            std::fs::remove_dir_all(&staging)
                .with_context(|| format!("removing {}", staging.display()))?;
        }
        std::fs::create_dir(&staging).with_context(|| {
            format!(
                "--out {}: cannot write beside it (creating {})",
                target.display(),
                staging.display()
            )
        })?;
        Ok(OutputSet {
            target: target.to_path_buf(),
            staging,
            command: command.into(),
            committed: false,
            staged: 0,
            fail_after: std::env::var(FAIL_AFTER_VAR)
                .ok()
                .and_then(|v| v.parse().ok()),
        })
    }

    /// Where the command writes its files.
    pub fn dir(&self) -> &Path {
        &self.staging
    }

    /// Counts one more staged file, failing when the test-only limit is hit.
    fn stage_one(&mut self, rel: &str) -> Result<PathBuf> {
        if let Some(n) = self.fail_after {
            if self.staged >= n {
                bail!("{FAIL_AFTER_VAR}={n}: failing before {rel}, as asked (test-only)");
            }
        }
        self.staged += 1;
        Ok(self.staging.join(rel))
    }

    /// Writes one file of the set (`rel` relative to the set, `/`-separated).
    pub fn write(&mut self, rel: &str, bytes: &[u8]) -> Result<()> {
        let path = self.stage_one(rel)?;
        model::io::write_atomic(&path, bytes)?;
        Ok(())
    }

    /// Puts the existing file `src` into the set as `rel`: a hard link (the
    /// staging directory is beside `--out`, so on the same file system), or
    /// a copy where links are not allowed.
    pub fn link(&mut self, src: &Path, rel: &str) -> Result<()> {
        let path = self.stage_one(rel)?;
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("creating {}", parent.display()))?;
        }
        if std::fs::hard_link(src, &path).is_err() {
            std::fs::copy(src, &path).with_context(|| {
                format!("copying {} into {}", src.display(), self.staging.display())
            })?;
        }
        Ok(())
    }

    /// Lists the staged files in `outputs.json` and swaps the set into
    /// place; returns the listing.
    pub fn commit(mut self) -> Result<Listing> {
        let files = relative_files(&self.staging)?;
        let listing = Listing {
            tool: "spreadcam".into(),
            command: self.command.clone(),
            run_id: content_id(&self.staging, &files)?,
            files,
        };
        let text = serde_json::to_string_pretty(&listing)? + "\n";
        model::io::write_atomic(&self.staging.join(LISTING), text.as_bytes())?;
        swap_into_place(&self.staging, &self.target)?;
        self.committed = true;
        // The staging path now holds the old set (or nothing).
        if self.staging.exists() {
            std::fs::remove_dir_all(&self.staging)
                .with_context(|| format!("removing the old set at {}", self.staging.display()))?;
        }
        Ok(listing)
    }
}

impl Drop for OutputSet {
    /// A command that fails leaves the old set alone and its staged files
    /// are removed.
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

/// `target` may be replaced when absent, empty, a set of ours, or (given
/// a journal's `marker`) a directory holding that marker. Called by
/// [`OutputSet::begin`], and by a command that writes a journal before it
/// begins its set.
pub fn check_replaceable(target: &Path, marker: Option<&str>) -> Result<()> {
    if target.file_name().is_none() {
        bail!(
            "--out {}: name a directory (not `.`, `..` or `/`)",
            target.display()
        );
    }
    let meta = match std::fs::symlink_metadata(target) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e).with_context(|| format!("--out {}", target.display())),
    };
    if !meta.is_dir() {
        bail!("--out {} exists and is not a directory", target.display());
    }
    let mut entries =
        std::fs::read_dir(target).with_context(|| format!("--out {}", target.display()))?;
    if entries.next().is_none() || read_listing(target).is_ok() {
        return Ok(());
    }
    if marker.is_some_and(|m| target.join(m).is_file()) {
        return Ok(());
    }
    bail!(
        "--out {} holds files that spreadcam did not write (no {LISTING}); \
         the whole directory is replaced by the new outputs, so name an empty or new directory",
        target.display()
    )
}

/// Reads the listing of a set spreadcam wrote.
pub fn read_listing(dir: &Path) -> Result<Listing> {
    let path = dir.join(LISTING);
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let listing: Listing =
        serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))?;
    if listing.tool != "spreadcam" {
        bail!("{}: not a spreadcam listing", path.display());
    }
    Ok(listing)
}

/// When `file` lies in a directory holding a set's listing, checks that the
/// set lists it: a reader never mixes a set's files with a stray one.
pub fn check_listed(file: &Path) -> Result<()> {
    let dir = parent_of(file);
    if !dir.join(LISTING).exists() {
        return Ok(());
    }
    let listing = read_listing(&dir)?;
    let name = file
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    if !listing.files.contains(&name) {
        bail!(
            "{} is not part of the {} set in {} ({LISTING}, run id {})",
            file.display(),
            listing.command,
            dir.display(),
            listing.run_id
        );
    }
    Ok(())
}

/// Refuses an `--out` that is the directory `input_dir` a command reads
/// from: the whole directory is replaced, so its inputs would go.
pub fn refuse_input_dir(target: &Path, input_dir: &Path, what: &str) -> Result<()> {
    if let (Ok(a), Ok(b)) = (target.canonicalize(), input_dir.canonicalize()) {
        if a == b {
            bail!(
                "--out {} is the directory of {what}: the whole directory is replaced \
                 by the new outputs, so name another",
                target.display()
            );
        }
    }
    Ok(())
}

/// Staging directories of runs that were killed.
fn remove_stale_staging(target: &Path, parent: &Path) {
    let prefix = staging_prefix(target);
    if let Ok(entries) = std::fs::read_dir(parent) {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(&prefix) {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
}

fn relative_files(root: &Path) -> Result<Vec<String>> {
    let mut out = Vec::new();
    let mut stack = vec![root.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).with_context(|| format!("listing {}", dir.display()))? {
            let path = e?.path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let rel = path.strip_prefix(root).expect("under the root");
                let rel = rel.to_string_lossy().replace('\\', "/");
                if rel != LISTING {
                    out.push(rel);
                }
            }
        }
    }
    out.sort();
    Ok(out)
}

fn content_id(root: &Path, files: &[String]) -> Result<String> {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h ^= b as u64;
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for f in files {
        eat(f.as_bytes());
        eat(&[0]);
        eat(&std::fs::read(root.join(f)).with_context(|| format!("reading {f}"))?);
        eat(&[0xff]);
    }
    Ok(format!("{h:016x}"))
}

/// Puts `staging` at `target`: an atomic exchange when `target` exists,
/// a rename when it does not.
fn swap_into_place(staging: &Path, target: &Path) -> Result<()> {
    if std::fs::symlink_metadata(target).is_err() {
        return std::fs::rename(staging, target)
            .with_context(|| format!("moving the outputs into {}", target.display()));
    }
    rustix::fs::renameat_with(
        rustix::fs::CWD,
        staging,
        rustix::fs::CWD,
        target,
        rustix::fs::RenameFlags::EXCHANGE,
    )
    .with_context(|| format!("exchanging the new outputs with {}", target.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(set: &OutputSet, name: &str, text: &str) {
        let p = set.dir().join(name);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    }

    #[test]
    fn a_new_set_replaces_the_old_one_whole() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        let set = OutputSet::begin(&out, "render").unwrap();
        write(&set, "exposure-000.png", "a");
        write(&set, "exposure-001.png", "b");
        let first = set.commit().unwrap();
        assert_eq!(first.files, vec!["exposure-000.png", "exposure-001.png"]);
        // A second run with fewer files leaves no stale file behind.
        let set = OutputSet::begin(&out, "render").unwrap();
        write(&set, "exposure-000.png", "c");
        write(&set, "sub/x.csv", "d");
        let second = set.commit().unwrap();
        assert_eq!(
            relative_files(&out).unwrap(),
            vec!["exposure-000.png", "sub/x.csv"]
        );
        assert_eq!(read_listing(&out).unwrap(), second);
        assert_ne!(first.run_id, second.run_id);
        assert_eq!(
            std::fs::read_to_string(out.join("exposure-000.png")).unwrap(),
            "c"
        );
        // Nothing is left beside it.
        let names: Vec<_> = std::fs::read_dir(tmp.path())
            .unwrap()
            .flatten()
            .map(|e| e.file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("out")]);
    }

    #[test]
    fn a_failed_run_leaves_the_old_set() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out");
        let set = OutputSet::begin(&out, "measure").unwrap();
        write(&set, "summary.json", "old");
        set.commit().unwrap();
        {
            let set = OutputSet::begin(&out, "measure").unwrap();
            write(&set, "summary.json", "new, half written");
            // Dropped without commit: the command failed.
        }
        assert_eq!(
            std::fs::read_to_string(out.join("summary.json")).unwrap(),
            "old"
        );
        assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 1);
    }

    #[test]
    fn foreign_directories_are_refused_and_kept() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("mine");
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join("thesis.tex"), "precious").unwrap();
        let err = OutputSet::begin(&out, "measure").unwrap_err().to_string();
        assert!(err.contains("did not write"), "{err}");
        assert_eq!(
            std::fs::read_to_string(out.join("thesis.tex")).unwrap(),
            "precious"
        );
        // An empty directory is fine.
        let empty = tmp.path().join("empty");
        std::fs::create_dir(&empty).unwrap();
        OutputSet::begin(&empty, "measure")
            .unwrap()
            .commit()
            .unwrap();
    }

    #[test]
    fn a_journal_is_accepted_by_its_marker_and_linked_into_the_set() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("sweep");
        std::fs::create_dir_all(out.join("cases")).unwrap();
        std::fs::write(out.join("manifest.json"), "{}").unwrap();
        std::fs::write(out.join("cases/case-00000.json"), "r0").unwrap();
        // Without the marker's say-so the directory is foreign.
        assert!(OutputSet::begin(&out, "sweep").is_err());
        let mut set = OutputSet::begin_journal(&out, "sweep", "manifest.json").unwrap();
        set.link(&out.join("cases/case-00000.json"), "cases/case-00000.json")
            .unwrap();
        set.link(&out.join("manifest.json"), "manifest.json")
            .unwrap();
        set.write("sweep.csv", b"case\n0\n").unwrap();
        let listing = set.commit().unwrap();
        assert_eq!(
            listing.files,
            vec!["cases/case-00000.json", "manifest.json", "sweep.csv"]
        );
        assert_eq!(
            std::fs::read_to_string(out.join("cases/case-00000.json")).unwrap(),
            "r0"
        );
        assert_eq!(std::fs::read_dir(tmp.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_file_beside_a_listing_must_be_listed() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("render");
        let mut set = OutputSet::begin(&out, "render").unwrap();
        set.write("rig.toml", b"x").unwrap();
        let id = set.commit().unwrap().run_id;
        check_listed(&out.join("rig.toml")).unwrap();
        std::fs::write(out.join("other.toml"), "y").unwrap();
        let err = check_listed(&out.join("other.toml"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("is not part of the render set"), "{err}");
        assert!(err.contains(&id), "{err}");
        // A file in a directory without a listing is not checked.
        std::fs::write(tmp.path().join("loose.toml"), "z").unwrap();
        check_listed(&tmp.path().join("loose.toml")).unwrap();
    }

    #[test]
    fn an_input_directory_is_no_output_directory() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("render");
        std::fs::create_dir(&dir).unwrap();
        let err = refuse_input_dir(&dir, &dir.join("."), "the rig")
            .unwrap_err()
            .to_string();
        assert!(err.contains("is the directory of the rig"), "{err}");
        refuse_input_dir(&tmp.path().join("new"), &dir, "the rig").unwrap();
        refuse_input_dir(&tmp.path().join("other"), &dir, "the rig").unwrap();
    }

    #[test]
    fn the_same_content_has_the_same_id() {
        let tmp = tempfile::tempdir().unwrap();
        let mut ids = Vec::new();
        for name in ["a", "b"] {
            let set = OutputSet::begin(&tmp.path().join(name), "check").unwrap();
            write(&set, "checks.json", "[1]");
            ids.push(set.commit().unwrap().run_id);
        }
        assert_eq!(ids[0], ids[1]);
    }
}
