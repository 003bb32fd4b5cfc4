//! The robot file of a run: found (`--robot`, else the task's `robot_file`, else the
//! defaults, which describe the emulated robot), overridden by the run's flags, checked again,
//! and written beside the task for the plant to read its protective limits from.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use shared_types::robot::{
    check_robot, load_robot_file, ControlMode, KrcLink, LoadError, RobotFile, TauZSource,
};
use shared_types::schema::ResolvedTask;

/// The run's flags that override single fields of the robot file.
#[derive(Debug, Clone, Default)]
pub struct RobotFlags {
    /// `--robot`: the robot file, instead of the task's.
    pub file: Option<PathBuf>,
    /// `--krc`: the KRC's address and port.
    pub krc: Option<SocketAddr>,
    /// `--mode`.
    pub mode: Option<ControlMode>,
    /// `--tau-z-source`.
    pub tau_z_source: Option<TauZSource>,
    /// `--tool-offset`, m.
    pub tool_offset: Option<[f64; 3]>,
}

/// The robot file a run names, if it names one: the flag's, else the task's (relative to the
/// task file).
pub fn robot_file_of(task: &ResolvedTask, flags: &RobotFlags) -> Option<PathBuf> {
    flags.file.clone().or_else(|| {
        task.task.robot_file.as_ref().map(|file| {
            let dir = task.source.parent().unwrap_or(Path::new("."));
            dir.join(file)
        })
    })
}

/// The robot of a run, with the flags applied.
pub fn resolve(task: &ResolvedTask, flags: &RobotFlags) -> Result<RobotFile, LoadError> {
    let source = robot_file_of(task, flags);
    let mut robot = match &source {
        Some(path) => load_robot_file(path)?,
        None => RobotFile::default(),
    };
    if let Some(krc) = flags.krc {
        let bind = robot.krc.as_ref().and_then(|k| k.bind);
        robot.krc = Some(KrcLink {
            address: krc.ip(),
            port: krc.port(),
            bind,
        });
    }
    if let Some(mode) = flags.mode {
        robot.control.mode = mode;
    }
    if let Some(source) = flags.tau_z_source {
        robot.control.tau_z_source = source;
    }
    if let Some(offset) = flags.tool_offset {
        robot.tool.offset = offset;
    }
    let named = source.unwrap_or_else(|| PathBuf::from("(command line)"));
    check_robot(&robot, &named)?;
    Ok(robot)
}

/// The KRC the robot file and flags name, as an address to reach it at.
pub fn krc_address(robot: &RobotFile) -> Option<SocketAddr> {
    robot
        .krc
        .as_ref()
        .map(|k| SocketAddr::new(k.address, k.port))
}

/// Parses `--mode`.
pub fn parse_mode(text: &str) -> Result<ControlMode, String> {
    match text {
        "cartesian" => Ok(ControlMode::Cartesian),
        "joint" => Ok(ControlMode::Joint),
        _ => Err(format!("`{text}` is not a mode: cartesian or joint")),
    }
}

/// Parses `--tau-z-source`.
pub fn parse_tau_z_source(text: &str) -> Result<TauZSource, String> {
    match text {
        "joint7" => Ok(TauZSource::Joint7),
        "tcp" => Ok(TauZSource::Tcp),
        _ => Err(format!("`{text}` is not a tau_z source: joint7 or tcp")),
    }
}

/// Parses `--tool-offset X,Y,Z`.
pub fn parse_tool_offset(text: &str) -> Result<[f64; 3], String> {
    fri_driver::mounting::parse_numbers::<3>(text)
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::schema::default_task;

    fn task_in(dir: &Path, robot_file: Option<&str>) -> ResolvedTask {
        let mut task = default_task();
        task.source = dir.join("task.toml");
        task.task.robot_file = robot_file.map(String::from);
        task
    }

    #[test]
    fn without_a_file_the_robot_is_the_emulated_one() {
        let robot = resolve(&default_task(), &RobotFlags::default()).unwrap();
        assert_eq!(robot, RobotFile::default());
        assert_eq!(krc_address(&robot), None);
    }

    #[test]
    fn the_task_names_its_robot_file_beside_it_and_the_flag_wins() {
        let dir = std::env::temp_dir().join(format!("robot-resolve-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("lab.toml"),
            "[krc]\naddress = \"198.18.0.2\"\n[control]\nmode = \"joint\"\n",
        )
        .unwrap();
        std::fs::write(dir.join("other.toml"), "[tool]\nmass_kg = 2.0\n").unwrap();
        let task = task_in(&dir, Some("lab.toml"));
        let robot = resolve(&task, &RobotFlags::default()).unwrap();
        assert_eq!(robot.control.mode, ControlMode::Joint);
        assert_eq!(
            krc_address(&robot),
            Some("198.18.0.2:49938".parse().unwrap())
        );
        let flags = RobotFlags {
            file: Some(dir.join("other.toml")),
            ..Default::default()
        };
        let robot = resolve(&task, &flags).unwrap();
        assert_eq!((robot.tool.mass_kg, robot.krc), (2.0, None));
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn flags_override_single_fields_and_are_checked_like_the_file() {
        let flags = RobotFlags {
            krc: Some("198.18.0.2:50000".parse().unwrap()),
            mode: Some(ControlMode::Joint),
            tau_z_source: Some(TauZSource::Tcp),
            tool_offset: Some([0.0, 0.0, 0.15]),
            ..Default::default()
        };
        let robot = resolve(&default_task(), &flags).unwrap();
        assert_eq!(robot.krc.as_ref().unwrap().port, 50000);
        assert_eq!(robot.control.mode, ControlMode::Joint);
        assert_eq!(robot.control.tau_z_source, TauZSource::Tcp);
        assert_eq!(robot.tool.offset, [0.0, 0.0, 0.15]);
        let too_long = RobotFlags {
            tool_offset: Some([0.0, 0.0, 2.0]),
            ..Default::default()
        };
        let e = resolve(&default_task(), &too_long).unwrap_err();
        assert_eq!(e.field, "tool.offset", "{e}");
    }

    #[test]
    fn a_missing_robot_file_is_an_error_naming_it() {
        let task = task_in(Path::new("/nonexistent"), Some("lab.toml"));
        let e = resolve(&task, &RobotFlags::default()).unwrap_err();
        assert!(e.to_string().starts_with("/nonexistent/lab.toml"), "{e}");
    }
}
