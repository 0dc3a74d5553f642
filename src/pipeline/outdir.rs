//! The output directory of a `flow` or `relperm` run: one run at a time, and never a run's
//! files beside another run's results.
//!
//! A run holds `DIR/.porekit.lock` (created exclusively, its pid inside) from before its
//! first write to its end, on success, error or stop signal alike; a lock whose pid is not
//! running (a run killed outright) is taken over with a warning. A directory that holds
//! files of another run (porekit's own file names only) is refused unless `--force`, which
//! removes those files first, or `--resume`, which goes on with the run they belong to. A
//! directory the run created and leaves empty (a run refused after the claim) is removed.

use crate::warn;
use anyhow::{bail, Context};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The lock file's name in the output directory.
pub const LOCK_FILE: &str = ".porekit.lock";

/// The command whose directory it is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Command {
    Flow,
    Relperm,
}

impl Command {
    fn name(self) -> &'static str {
        match self {
            Command::Flow => "flow",
            Command::Relperm => "relperm",
        }
    }
}

/// How a run may treat a directory that holds another run's files.
#[derive(Clone, Copy, Debug, Default)]
pub struct Claim {
    /// Remove them first.
    pub force: bool,
    /// Go on with the run they belong to (same command only).
    pub resume: bool,
}

/// The file of a flow or relperm run that `name` is, if any (a temporary `.tmp` of one
/// included): `(command, name)`, the command `None` for the names both write.
fn run_file(name: &str) -> Option<Option<Command>> {
    let name = name.strip_suffix(".tmp").unwrap_or(name);
    // `--axis all` writes one file per axis with the axis as suffix.
    let stem_of = |ext: &str| -> Option<&str> {
        let stem = name.strip_suffix(ext)?;
        Some(
            ["-x", "-y", "-z"]
                .iter()
                .find_map(|sfx| stem.strip_suffix(sfx))
                .unwrap_or(stem),
        )
    };
    let flow = [
        (".csv", "history"),
        (".svg", "convergence"),
        (".png", "convergence"),
        (".vtu", "flow"),
    ];
    if name == "flow.json" || flow.iter().any(|(ext, stem)| stem_of(ext) == Some(stem)) {
        return Some(Some(Command::Flow));
    }
    let relperm = [
        "relperm.json",
        "relperm.csv",
        "kr.svg",
        "kr.png",
        "recovery.svg",
        "recovery.png",
        "series.pvd",
    ];
    if relperm.contains(&name) {
        return Some(Some(Command::Relperm));
    }
    if stem_of(".h5").is_some_and(|stem| stem == "state" || stem == "checkpoint") {
        return Some(None);
    }
    None
}

/// A frame of a relperm `--vtk` series (`series/frame_NNNNN.vtu`, or its `.tmp`).
fn is_frame(name: &str) -> bool {
    let name = name.strip_suffix(".tmp").unwrap_or(name);
    name.strip_prefix("frame_")
        .and_then(|n| n.strip_suffix(".vtu"))
        .is_some_and(|n| n.len() == 5 && n.bytes().all(|b| b.is_ascii_digit()))
}

/// The files of earlier runs in `dir`: each path with the command that writes it.
fn run_files(dir: &Path) -> anyhow::Result<Vec<(PathBuf, Option<Command>)>> {
    let mut found = Vec::new();
    let list = |d: &Path| -> anyhow::Result<Vec<(String, PathBuf)>> {
        let mut out = Vec::new();
        for entry in std::fs::read_dir(d).with_context(|| format!("cannot list {}", d.display()))? {
            let entry = entry.with_context(|| format!("cannot list {}", d.display()))?;
            if entry.file_type().is_ok_and(|t| t.is_file()) {
                out.push((
                    entry.file_name().to_string_lossy().into_owned(),
                    entry.path(),
                ));
            }
        }
        Ok(out)
    };
    for (name, path) in list(dir)? {
        if let Some(command) = run_file(&name) {
            found.push((path, command));
        }
    }
    let series = dir.join("series");
    if series.is_dir() {
        for (name, path) in list(&series)? {
            if is_frame(&name) {
                found.push((path, Some(Command::Relperm)));
            }
        }
    }
    found.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(found)
}

/// Whether process `pid` is running (a pid that cannot be asked about counts as running).
fn alive(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return true;
    };
    // Signal 0 checks for the process without sending anything; EPERM: it runs as another
    // user. SAFETY: kill(2) takes plain integers and touches no memory of ours.
    let r = unsafe { libc::kill(pid, 0) };
    r == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
}

/// The output directory of a run, held until dropped.
#[derive(Debug)]
pub struct OutputDir {
    lock: PathBuf,
    /// Directories this claim created, deepest first: removed at the end if left empty.
    created: Vec<PathBuf>,
}

impl OutputDir {
    /// Create `dir` if needed, take its lock and check what it holds (see the module
    /// documentation).
    pub fn claim(dir: &Path, command: Command, claim: Claim) -> anyhow::Result<Self> {
        if dir.exists() && !dir.is_dir() {
            bail!("{}: the output directory is a file (-o)", dir.display());
        }
        let mut created: Vec<PathBuf> = dir
            .ancestors()
            .take_while(|d| !d.as_os_str().is_empty() && !d.exists())
            .map(Path::to_path_buf)
            .collect();
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create output directory {}", dir.display()))?;
        let lock = dir.join(LOCK_FILE);
        if let Err(e) = take_lock(&lock) {
            // A refused run leaves no directory of its own behind.
            remove_empty(&mut created);
            return Err(e);
        }
        let held = Self { lock, created };
        held.check_contents(dir, command, claim)?;
        Ok(held)
    }

    fn check_contents(&self, dir: &Path, command: Command, claim: Claim) -> anyhow::Result<()> {
        let found = run_files(dir)?;
        if found.is_empty() {
            return Ok(());
        }
        let names = |files: &[(PathBuf, Option<Command>)]| {
            let mut shown: Vec<String> = files
                .iter()
                .take(6)
                .map(|(p, _)| {
                    p.strip_prefix(dir)
                        .unwrap_or(p)
                        .to_string_lossy()
                        .into_owned()
                })
                .collect();
            if files.len() > 6 {
                shown.push(format!("and {} more", files.len() - 6));
            }
            shown.join(", ")
        };
        if claim.force {
            for (path, _) in &found {
                std::fs::remove_file(path)
                    .with_context(|| format!("--force: cannot remove {}", path.display()))?;
            }
            let series = dir.join("series");
            if series.is_dir() && std::fs::read_dir(&series).is_ok_and(|mut d| d.next().is_none()) {
                let _ = std::fs::remove_dir(&series);
            }
            warn!(
                "--force: removed {} file(s) of an earlier run from {} ({})",
                found.len(),
                dir.display(),
                names(&found)
            );
            return Ok(());
        }
        let other: Vec<_> = found
            .iter()
            .filter(|(_, c)| c.is_some_and(|c| c != command))
            .cloned()
            .collect();
        if claim.resume && other.is_empty() {
            return Ok(());
        }
        if claim.resume {
            bail!(
                "{}: --resume, but the directory holds the results of another command ({}), not of a {} run: choose its own -o, or add --force to replace them",
                dir.display(),
                names(&other),
                command.name()
            );
        }
        bail!(
            "{}: the directory holds the results of an earlier run ({}); choose another -o, add --force to replace them, or --resume to continue that run",
            dir.display(),
            names(&found)
        )
    }
}

/// Remove the directories in `created` (deepest first) that are empty.
fn remove_empty(created: &mut Vec<PathBuf>) {
    for d in created.drain(..) {
        if std::fs::remove_dir(&d).is_err() {
            break;
        }
    }
}

/// Create the lock file with this process's pid, taking over a lock of a pid not running.
fn take_lock(lock: &Path) -> anyhow::Result<()> {
    let create = || {
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(lock)
    };
    let pid = std::process::id();
    let mut file = match create() {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            let text = std::fs::read_to_string(lock).unwrap_or_default();
            let holder = text.trim().parse::<u32>().ok();
            match holder {
                Some(other) if other != pid && alive(other) => bail!(
                    "{}: the output directory is in use by another porekit run (pid {other}); wait for it to end, or choose another -o (remove the lock file only if that process is no porekit run)",
                    lock.display()
                ),
                _ => {
                    warn!(
                        "{}: taking over the lock of {}, which is not running",
                        lock.display(),
                        holder.map_or("an unreadable pid".to_string(), |p| format!("pid {p}"))
                    );
                    // A run that finds the lock gone between these two lines is refused by
                    // `create_new`. Two runs taking over the same stale lock within that
                    // instant could both hold it (one removing the other's new file); the
                    // window is the time between reading the pid and removing the file.
                    let _ = std::fs::remove_file(lock);
                    create().map_err(|e| {
                        anyhow::anyhow!(
                            "{}: the output directory is in use by another porekit run ({e})",
                            lock.display()
                        )
                    })?
                }
            }
        }
        Err(e) => {
            return Err(e)
                .with_context(|| format!("cannot create the lock file {}", lock.display()))
        }
    };
    writeln!(file, "{pid}")
        .with_context(|| format!("cannot write the lock file {}", lock.display()))?;
    Ok(())
}

impl Drop for OutputDir {
    fn drop(&mut self) {
        // The lock is ours unless someone took it over as stale; leave theirs alone.
        let ours = std::fs::read_to_string(&self.lock)
            .is_ok_and(|t| t.trim() == std::process::id().to_string());
        if ours {
            let _ = std::fs::remove_file(&self.lock);
        }
        remove_empty(&mut self.created);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_files_are_porekit_names_only() {
        for name in [
            "flow.json",
            "history.csv",
            "history-y.csv",
            "convergence-z.png",
            "flow-x.vtu",
            "state.h5",
            "state-x.h5.tmp",
            "checkpoint-z.h5",
            "relperm.json",
            "kr.svg",
            "series.pvd",
        ] {
            assert!(run_file(name).is_some(), "{name}");
        }
        for name in [
            "notes.txt",
            "scene.h5",
            "flow.json.bak",
            "history-w.csv",
            "my-state.h5",
            "kr.pdf",
            "flow",
        ] {
            assert!(run_file(name).is_none(), "{name}");
        }
        assert!(is_frame("frame_00012.vtu") && is_frame("frame_00012.vtu.tmp"));
        assert!(!is_frame("frame_12.vtu") && !is_frame("frame_0001x.vtu"));
    }

    #[test]
    fn this_process_is_alive_and_an_ended_one_is_not() {
        assert!(alive(std::process::id()));
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id();
        child.wait().unwrap();
        assert!(!alive(pid));
    }
}
