//! Where a user's stacks keep their files: one private folder per user, so that one user's
//! stacks neither block nor see another's.
//!
//! `$XDG_RUNTIME_DIR/pushstack` when that is set, else `<tmp>/pushstack-<uid>`, mode 0700 and
//! refused if someone else owns it. Inside: `instances/<instance>/` (each stack's claimed run
//! directory) and `iceoryx2/` (iceoryx2's node and service files, see [`crate::ipc::config`]).
//! Every process of a stack works the folder out the same way from the same environment.

use std::fs::DirBuilder;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

/// The effective user id.
pub fn effective_uid() -> u32 {
    // SAFETY: geteuid(2) has no preconditions and cannot fail.
    unsafe { libc::geteuid() }
}

/// The user's folder, created private if missing.
pub fn user_root() -> Result<PathBuf> {
    // A runtime directory that is set but missing (a session without a login manager) is
    // passed over, as the XDG specification lets applications do.
    let root = match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(dir) if Path::new(&dir).is_absolute() && Path::new(&dir).is_dir() => {
            PathBuf::from(dir).join("pushstack")
        }
        _ => std::env::temp_dir().join(format!("pushstack-{}", effective_uid())),
    };
    private_dir(&root)?;
    Ok(root)
}

/// The folder of the stacks' run directories.
pub fn instances_dir() -> Result<PathBuf> {
    let dir = user_root()?.join("instances");
    private_dir(&dir)?;
    Ok(dir)
}

/// iceoryx2's folder for this user's stacks.
pub fn iceoryx2_dir() -> Result<PathBuf> {
    let dir = user_root()?.join("iceoryx2");
    private_dir(&dir)?;
    Ok(dir)
}

/// Make `dir` (one level) a directory of ours that nobody else can enter.
pub fn private_dir(dir: &Path) -> Result<()> {
    match DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(e).with_context(|| format!("cannot create {}", dir.display())),
    }
    // Not followed: a symbolic link planted in a shared temp directory is refused.
    let meta = std::fs::symlink_metadata(dir)
        .with_context(|| format!("cannot inspect {}", dir.display()))?;
    if !meta.is_dir() {
        bail!(
            "{} is not a directory: remove it, or set XDG_RUNTIME_DIR",
            dir.display()
        );
    }
    let uid = effective_uid();
    if meta.uid() != uid {
        bail!(
            "{} belongs to user {}, not to you (user {uid}): remove it, or set XDG_RUNTIME_DIR",
            dir.display(),
            meta.uid()
        );
    }
    if meta.mode() & 0o077 != 0 {
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))
            .with_context(|| format!("cannot make {} private", dir.display()))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_private_dir_is_made_owner_only_and_another_kind_is_refused() {
        let base = std::env::temp_dir().join(format!("paths-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        std::fs::create_dir_all(&base).unwrap();
        let dir = base.join("open");
        std::fs::create_dir(&dir).unwrap();
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
        private_dir(&dir).unwrap();
        assert_eq!(std::fs::metadata(&dir).unwrap().mode() & 0o777, 0o700);
        let file = base.join("file");
        std::fs::write(&file, "x").unwrap();
        let err = private_dir(&file).unwrap_err().to_string();
        assert!(err.contains("is not a directory"), "{err}");
        let link = base.join("link");
        std::os::unix::fs::symlink(&dir, &link).unwrap();
        assert!(private_dir(&link).is_err(), "a symbolic link was followed");
        std::fs::remove_dir_all(&base).unwrap();
    }
}
