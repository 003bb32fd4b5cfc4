//! The tests' own Python: one virtual environment under cargo's target directory with the
//! packages of `tests/python/requirements.txt`, made on first use and remade when that file
//! changes, so that `cargo test` alone sets up what the Python checks need.

use std::io::Write;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The requirements, compiled in: a changed file is a changed environment.
const REQUIREMENTS: &str = include_str!("../../python/requirements.txt");

/// The venv's interpreter, the environment made or brought up to date first. Tests of several
/// files may ask at once; a file lock lets one of them build it while the others wait.
pub fn interpreter() -> PathBuf {
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("pyenv");
    let python = root.join("bin").join("python3");
    let lock_path = root.with_extension("lock");
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lock_path)
        .unwrap_or_else(|e| panic!("{}: {e}", lock_path.display()));
    // SAFETY: flock on a descriptor we own; the lock ends when `lock` is dropped.
    let locked = unsafe { libc::flock(lock.as_raw_fd(), libc::LOCK_EX) };
    assert_eq!(locked, 0, "could not lock {}", lock_path.display());

    let stamp = root.join("requirements.stamp");
    if python.exists() && std::fs::read_to_string(&stamp).ok().as_deref() == Some(REQUIREMENTS) {
        return python;
    }
    let _ = std::fs::remove_dir_all(&root);
    run(Command::new("python3").args(["-m", "venv"]).arg(&root));
    let requirements = root.join("requirements.txt");
    std::fs::write(&requirements, REQUIREMENTS).expect("write requirements");
    run(Command::new(&python)
        .args([
            "-m",
            "pip",
            "install",
            "--quiet",
            "--disable-pip-version-check",
            "-r",
        ])
        .arg(&requirements));
    let mut file = std::fs::File::create(&stamp).expect("stamp");
    file.write_all(REQUIREMENTS.as_bytes()).expect("stamp");
    python
}

fn run(command: &mut Command) {
    let shown = format!("{command:?}");
    let output = command
        .output()
        .unwrap_or_else(|e| panic!("{shown}: {e} (the Python checks need python3 with venv)"));
    assert!(
        output.status.success(),
        "{shown} failed:\n{}\n{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
}
