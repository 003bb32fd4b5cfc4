//! Every ROS 2 type the stack speaks, by full name, and the forms derived from the definitions:
//! a type's schema with its dependencies (as rosbag2 and Foxglove read them) and the
//! `pushstack_msgs` interface package that ROS 2 computers build to decode the stack's own
//! messages.

use shared_types::describe::{Described, Record};
use shared_types::{
    ActionCommand, ActionStatus, LinkDiagnostics, ObjectPoses, RobotState, TwistCommand,
};

use crate::own::{self, PACKAGE};
use crate::standard;

/// The stack's own messages that travel over ROS 2, each with a header.
pub fn own_messages() -> Vec<&'static Record> {
    vec![
        RobotState::RECORD,
        TwistCommand::RECORD,
        ActionCommand::RECORD,
        ActionStatus::RECORD,
        ObjectPoses::RECORD,
        LinkDiagnostics::RECORD,
    ]
}

/// The parts the own messages nest that are messages of their own (no header).
fn own_parts() -> Vec<&'static Record> {
    let mut parts = Vec::new();
    for record in own_messages() {
        own::own_parts(record, &mut parts);
    }
    parts
}

/// Every own definition: the messages (stamped) and their parts (not).
fn own_definitions() -> Vec<(String, String)> {
    let messages = own_messages()
        .into_iter()
        .map(|r| (own::type_name(r), own::definition(r, true)));
    let parts = own_parts()
        .into_iter()
        .map(|r| (own::type_name(r), own::definition(r, false)));
    messages.chain(parts).collect()
}

/// The definition of the type `full_name` (`package/msg/Name`), if the stack knows it.
pub fn definition_of(full_name: &str) -> Option<String> {
    standard::definitions()
        .into_iter()
        .chain(own_definitions())
        .find(|(name, _)| name == full_name)
        .map(|(_, text)| text)
}

/// A type the stack does not know.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("no ROS 2 definition of {0}")]
pub struct UnknownType(pub String);

/// The nested types a definition uses directly, as full names, in order of first use.
pub fn dependencies(definition: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for line in definition.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        // Constants are of primitive types.
        if line.is_empty() || line.contains('=') {
            continue;
        }
        let Some(ty) = line.split_whitespace().next() else {
            continue;
        };
        let ty = ty.split('[').next().unwrap_or(ty);
        if let Some((package, name)) = ty.split_once('/') {
            let full = format!("{package}/msg/{name}");
            if !out.contains(&full) {
                out.push(full);
            }
        }
    }
    out
}

/// The line rosbag2 puts between a schema's definitions.
const SEPARATOR: &str =
    "================================================================================";

/// The schema of `full_name` as ROS 2 tools write it (`ros2msg` encoding): its definition,
/// then each type it uses, directly or not, once, under `MSG: package/Name`.
pub fn schema(full_name: &str) -> Result<String, UnknownType> {
    let mut text = definition_of(full_name).ok_or_else(|| UnknownType(full_name.to_string()))?;
    let mut pending = dependencies(&text);
    let mut written: Vec<String> = Vec::new();
    while let Some(next) = pending.first().cloned() {
        pending.remove(0);
        if written.contains(&next) {
            continue;
        }
        let definition = definition_of(&next).ok_or_else(|| UnknownType(next.clone()))?;
        text.push_str(&format!(
            "\n{SEPARATOR}\nMSG: {}\n{definition}",
            own::short_name(&next)
        ));
        pending.extend(dependencies(&definition));
        written.push(next);
    }
    Ok(text)
}

/// The files of the `pushstack_msgs` interface package, by path within it: one `.msg` per own
/// message and part, `package.xml` and `CMakeLists.txt`. A ROS 2 workspace builds it with
/// `colcon build` to echo, record and plot the stack's own topics.
pub fn package_files() -> Vec<(String, String)> {
    let mut files: Vec<(String, String)> = own_definitions()
        .into_iter()
        .map(|(name, text)| {
            let leaf = name.rsplit('/').next().unwrap_or(&name).to_string();
            (format!("msg/{leaf}.msg"), text)
        })
        .collect();
    let mut used: Vec<String> = Vec::new();
    for (_, text) in &files {
        for dep in dependencies(text) {
            let package = dep.split('/').next().unwrap_or("").to_string();
            if package != PACKAGE && !used.contains(&package) {
                used.push(package);
            }
        }
    }
    used.sort();
    let msgs: Vec<String> = files
        .iter()
        .map(|(path, _)| format!("  \"{path}\""))
        .collect();
    files.push(("package.xml".into(), package_xml(&used)));
    files.push((
        "CMakeLists.txt".into(),
        cmake_lists(&msgs.join("\n"), &used),
    ));
    files
}

fn package_xml(dependencies: &[String]) -> String {
    let depends: String = dependencies
        .iter()
        .map(|d| format!("  <depend>{d}</depend>\n"))
        .collect();
    format!(
        r#"<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!-- Generated from the stack's message descriptions: do not edit. -->
<package format="3">
  <name>{PACKAGE}</name>
  <version>{version}</version>
  <description>The messages of the pushstack force-guided pushing stack, as its ROS 2 bridge publishes them.</description>
  <maintainer email="maintainers@pushstack.invalid">pushstack maintainers</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
{depends}  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
"#,
        version = env!("CARGO_PKG_VERSION"),
    )
}

fn cmake_lists(msgs: &str, dependencies: &[String]) -> String {
    let finds: String = dependencies
        .iter()
        .map(|d| format!("find_package({d} REQUIRED)\n"))
        .collect();
    format!(
        "# Generated from the stack's message descriptions: do not edit.\n\
cmake_minimum_required(VERSION 3.8)\n\
project({PACKAGE})\n\
\n\
find_package(ament_cmake REQUIRED)\n\
find_package(rosidl_default_generators REQUIRED)\n\
{finds}\n\
rosidl_generate_interfaces(${{PROJECT_NAME}}\n\
{msgs}\n  DEPENDENCIES {deps}\n)\n\
\n\
ament_package()\n",
        deps = dependencies.join(" "),
    )
}
