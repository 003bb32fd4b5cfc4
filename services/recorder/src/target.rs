//! Where a recording may be written: a path the user meant for one. A recording never
//! replaces a file that is not itself a recording of this stack (a task file given to
//! `--record` by mistake, notes, another program's MCAP), and a folder that does not exist is
//! said at once rather than after the stack has started.

use std::io::Read;
use std::path::Path;

use mcap::read::{LinearReader, Options};
use mcap::records::Record;

/// What the recorder writes as the MCAP header's library, followed by its version.
pub const LIBRARY: &str = "pushstack-recorder";

/// Enough of a file to hold the MCAP magic and its header record.
const HEADER_BYTES: u64 = 4096;

/// Whether `path` may receive a recording: an `.mcap` name in an existing folder, and either
/// a new file or a recording this stack wrote. The error says what to do instead.
pub fn check_recording_path(path: &Path) -> Result<(), String> {
    let shown = path.display();
    if path.extension().and_then(|e| e.to_str()) != Some("mcap") {
        return Err(format!(
            "a recording is an .mcap file; `{shown}` is not one (a task file goes before \
             the options: `supervisor run TASK --record`)"
        ));
    }
    let folder = match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir,
        _ => Path::new("."),
    };
    if !folder.is_dir() {
        return Err(format!(
            "cannot record to {shown}: the folder {} does not exist",
            folder.display()
        ));
    }
    match std::fs::symlink_metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(format!("cannot record to {shown}: {e}")),
        Ok(meta) if !meta.is_file() => Err(format!(
            "refusing to record to {shown}: it is not a regular file"
        )),
        Ok(_) if is_our_recording(path) => Ok(()),
        Ok(_) => Err(format!(
            "refusing to overwrite {shown}: it is not a recording of this stack"
        )),
    }
}

/// The name a recording's figures and tables are named after: its file name without `.mcap`.
pub fn recording_stem(path: &Path) -> String {
    path.file_stem()
        .map_or_else(|| "run".to_string(), |s| s.to_string_lossy().into_owned())
}

/// Whether the file starts as the recorder starts every recording: MCAP magic, then a header
/// naming [`LIBRARY`]. A recording cut short by a kill still does.
fn is_our_recording(path: &Path) -> bool {
    let mut start = Vec::new();
    let read = std::fs::File::open(path)
        .and_then(|f| f.take(HEADER_BYTES).read_to_end(&mut start))
        .is_ok();
    if !read {
        return false;
    }
    let Ok(mut records) = LinearReader::new_with_options(&start, Options::IgnoreEndMagic.into())
    else {
        return false;
    };
    matches!(
        records.next(),
        Some(Ok(Record::Header(header))) if header.library.starts_with(LIBRARY)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        let dir =
            std::env::temp_dir().join(format!("recorder-target-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_new_mcap_name_in_an_existing_folder_is_fine_and_anything_else_is_said() {
        let dir = scratch("names");
        assert_eq!(check_recording_path(&dir.join("run.mcap")), Ok(()));
        let task = check_recording_path(&dir.join("task.toml")).unwrap_err();
        assert!(task.contains("supervisor run TASK --record"), "{task}");
        let missing = check_recording_path(&dir.join("no/such/run.mcap")).unwrap_err();
        assert!(missing.contains("does not exist"), "{missing}");
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn only_a_recording_of_this_stack_is_replaced() {
        let dir = scratch("overwrite");
        let notes = dir.join("notes.mcap");
        std::fs::write(&notes, "my notes").unwrap();
        let e = check_recording_path(&notes).unwrap_err();
        assert!(e.contains("not a recording of this stack"), "{e}");
        // Another program's MCAP is not ours either.
        let other = dir.join("other.mcap");
        let mut writer = mcap::WriteOptions::new()
            .library("someone-else 1.0")
            .create(std::io::BufWriter::new(
                std::fs::File::create(&other).unwrap(),
            ))
            .unwrap();
        writer.finish().unwrap();
        drop(writer);
        assert!(check_recording_path(&other).is_err());
        let ours = dir.join("ours.mcap");
        let mut writer = mcap::WriteOptions::new()
            .library(format!("{LIBRARY} 0.1.0"))
            .create(std::io::BufWriter::new(
                std::fs::File::create(&ours).unwrap(),
            ))
            .unwrap();
        writer.finish().unwrap();
        drop(writer);
        assert_eq!(check_recording_path(&ours), Ok(()));
        std::fs::remove_dir_all(&dir).ok();
    }
}
