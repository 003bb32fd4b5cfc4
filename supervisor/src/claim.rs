//! One owner per instance, and a private run directory for it.
//!
//! Two stacks with one instance name would share every topic: one plant would apply both
//! controllers' commands. A supervisor therefore claims its instance before it starts
//! anything: it creates `<run root>/<instance>/` and holds an exclusive lock on the `owner`
//! file inside, which names its process. The kernel drops the lock when the process dies,
//! however it dies, so a claim whose lock can be taken is stale by definition: its directory is
//! removed at the next start, and a new stack may take its name over.
//!
//! The claims live in the user's private folder ([`runtime::paths::instances_dir`]), so that one
//! user's stacks neither block nor see another's files.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use runtime::paths::private_dir;

/// The lock file inside a claimed run directory.
const OWNER_FILE: &str = "owner";
/// The root's own lock: claims are taken and stale ones swept under it, never at once.
const ROOT_LOCK: &str = ".lock";

/// Why an instance cannot be claimed, when it is in use.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "instance `{instance}` is in use by the stack of process {owner}: stop that stack first, \
     or give this one another --instance"
)]
pub struct InstanceInUse {
    /// The instance asked for.
    pub instance: String,
    /// The process holding it, as its owner file names it ("unknown" if it does not).
    pub owner: String,
}

/// An instance name is a directory name and part of every topic's name: plain characters only.
pub fn check_instance_name(instance: &str) -> Result<()> {
    let plain = |c: char| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.');
    if instance.is_empty() || instance.len() > 64 {
        bail!(
            "the instance name must have 1 to 64 characters, not {}",
            instance.len()
        );
    }
    if instance.starts_with('.') || !instance.chars().all(plain) {
        bail!(
            "invalid instance name `{instance}`: use letters, digits, `-`, `_` and `.`, not \
             starting with `.`"
        );
    }
    Ok(())
}

/// Hold the root's lock for the life of the value.
fn lock_root(root: &Path) -> Result<File> {
    let path = root.join(ROOT_LOCK);
    let file = OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .with_context(|| format!("cannot open {}", path.display()))?;
    file.lock()
        .with_context(|| format!("cannot lock {}", path.display()))?;
    Ok(file)
}

/// A claimed instance: its run directory, locked for as long as the value lives. Dropping it
/// removes the directory.
#[derive(Debug)]
pub struct Claim {
    instance: String,
    dir: PathBuf,
    // The lock lives as long as the file is open.
    _owner: File,
}

impl Claim {
    /// Claim `instance` under `root`. A claim whose owner died is taken over with a notice; a
    /// live one is refused with [`InstanceInUse`] (found with `downcast_ref`).
    pub fn take(root: &Path, instance: &str) -> Result<Self> {
        check_instance_name(instance)?;
        let _root_lock = lock_root(root)?;
        let dir = root.join(instance);
        private_dir(&dir)?;
        let path = dir.join(OWNER_FILE);
        let mut owner = OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(&path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        let mut previous = String::new();
        // An owner file that cannot be read names nobody; the lock alone decides.
        let _ = owner.read_to_string(&mut previous);
        let previous = previous.trim().to_string();
        match owner.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                return Err(InstanceInUse {
                    instance: instance.to_string(),
                    owner: if previous.is_empty() {
                        "unknown".into()
                    } else {
                        previous
                    },
                }
                .into())
            }
            Err(TryLockError::Error(e)) => {
                return Err(e).with_context(|| format!("cannot lock {}", path.display()))
            }
        }
        if !previous.is_empty() {
            tracing::warn!(
                "instance `{instance}`: taking over the claim of process {previous}, which is \
                 no longer running"
            );
        }
        owner.set_len(0)?;
        owner.seek(SeekFrom::Start(0))?;
        writeln!(owner, "{}", std::process::id())
            .with_context(|| format!("cannot write {}", path.display()))?;
        Ok(Self {
            instance: instance.to_string(),
            dir,
            _owner: owner,
        })
    }

    /// The instance claimed.
    pub fn instance(&self) -> &str {
        &self.instance
    }

    /// Its run directory (the resolved task file, scratch files).
    pub fn dir(&self) -> &Path {
        &self.dir
    }
}

impl Drop for Claim {
    fn drop(&mut self) {
        // Removed while the lock is still held, so no other start can take a half-removed
        // directory for its own.
        if let Err(e) = std::fs::remove_dir_all(&self.dir) {
            tracing::warn!(
                "could not remove the run directory {}: {e}",
                self.dir.display()
            );
        }
    }
}

/// Remove the run directories under `root` whose owner is gone (a supervisor killed with
/// SIGKILL leaves its directory), all but `spare`'s (which the caller takes over, with a
/// notice). Returns how many were removed.
pub fn remove_stale(root: &Path, spare: Option<&str>) -> Result<usize> {
    let _root_lock = lock_root(root)?;
    let mut removed = 0;
    let entries =
        std::fs::read_dir(root).with_context(|| format!("cannot list {}", root.display()))?;
    for entry in entries.flatten() {
        let dir = entry.path();
        let name = entry.file_name();
        if name == ROOT_LOCK
            || spare.is_some_and(|spare| name == spare)
            || !entry.file_type().is_ok_and(|t| t.is_dir())
        {
            continue;
        }
        // Claims are made under the root lock, which we hold: a directory without an owner
        // file is no claim in the making but a leftover.
        let stale = match File::open(dir.join(OWNER_FILE)) {
            Ok(owner) => match owner.try_lock() {
                Ok(()) => true,
                Err(TryLockError::WouldBlock) => false,
                Err(TryLockError::Error(e)) => {
                    tracing::warn!("cannot check the claim in {}: {e}", dir.display());
                    false
                }
            },
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => true,
            Err(e) => {
                tracing::warn!("cannot check the claim in {}: {e}", dir.display());
                false
            }
        };
        if stale {
            match std::fs::remove_dir_all(&dir) {
                Ok(()) => removed += 1,
                Err(e) => tracing::warn!("cannot remove the stale {}: {e}", dir.display()),
            }
        }
    }
    Ok(removed)
}

/// Claim `instance` in the user's folder, after removing the stale directories there.
pub fn claim_instance(instance: &str) -> Result<Claim> {
    let root = runtime::paths::instances_dir()?;
    match remove_stale(&root, Some(instance)) {
        Ok(0) => {}
        Ok(n) => tracing::info!("removed {n} stale run directories from {}", root.display()),
        Err(e) => tracing::warn!("could not sweep {}: {e:#}", root.display()),
    }
    Claim::take(&root, instance)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("claim-test-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        private_dir(&dir).unwrap();
        dir
    }

    #[test]
    fn a_live_claim_refuses_a_second_one_and_names_its_owner() {
        let root = root("live");
        let first = Claim::take(&root, "lab-1").unwrap();
        let second = Claim::take(&root, "lab-1").unwrap_err();
        let in_use = second.downcast_ref::<InstanceInUse>().expect("in use");
        assert_eq!(in_use.owner, std::process::id().to_string());
        assert!(second
            .to_string()
            .contains("`lab-1` is in use by the stack of process"));
        // Another name is free.
        let other = Claim::take(&root, "lab-2").unwrap();
        drop((first, other));
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_dropped_claim_removes_its_directory_and_frees_the_name() {
        let root = root("drop");
        let claim = Claim::take(&root, "lab").unwrap();
        let dir = claim.dir().to_path_buf();
        std::fs::write(dir.join("task.toml"), "x").unwrap();
        drop(claim);
        assert!(!dir.exists());
        let again = Claim::take(&root, "lab").unwrap();
        assert!(again.dir().exists());
        drop(again);
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn stale_directories_are_swept_and_live_ones_kept() {
        let root = root("sweep");
        // A claim left by a dead owner: an owner file naming it, and no lock.
        let dead = root.join("dead");
        private_dir(&dead).unwrap();
        std::fs::write(dead.join(OWNER_FILE), "999999\n").unwrap();
        std::fs::write(dead.join("task.toml"), "x").unwrap();
        // A directory with no owner file at all.
        private_dir(&root.join("leftover")).unwrap();
        let live = Claim::take(&root, "live").unwrap();
        let spared = root.join("spared");
        private_dir(&spared).unwrap();
        assert_eq!(remove_stale(&root, Some("spared")).unwrap(), 2);
        assert!(!dead.exists() && !root.join("leftover").exists());
        assert!(live.dir().exists() && spared.exists());
        drop(live);
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_stale_claim_is_taken_over() {
        let root = root("takeover");
        let dir = root.join("lab");
        private_dir(&dir).unwrap();
        std::fs::write(dir.join(OWNER_FILE), "999999\n").unwrap();
        let claim = Claim::take(&root, "lab").unwrap();
        let owner = std::fs::read_to_string(dir.join(OWNER_FILE)).unwrap();
        assert_eq!(owner.trim(), std::process::id().to_string());
        drop(claim);
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn instance_names_are_plain() {
        for good in ["lab-1", "a.b_c", "1234-00ab"] {
            check_instance_name(good).unwrap();
        }
        for bad in ["", "../x", "a/b", ".hidden", "sp ace", &"x".repeat(65)] {
            assert!(check_instance_name(bad).is_err(), "{bad:?} accepted");
        }
    }
}
