//! Test hosts: network namespaces a test makes and always removes, joined by veth pairs with
//! addresses from the benchmarking range 198.18.0.0/15. Nothing is sent anywhere else, and no
//! interface ever appears among the machine's own.

use std::path::Path;
use std::process::Command;

/// A test's hosts; dropping it removes them (and with them their veth pairs).
pub struct Hosts {
    names: Vec<String>,
}

/// Run `ip` (iproute2) with `args`, failing the test with its message if it fails.
pub fn ip(args: &[&str]) {
    let output = Command::new("ip")
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot run `ip` (iproute2): {e}"));
    assert!(
        output.status.success(),
        "ip {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&output.stderr)
    );
}

impl Hosts {
    /// No hosts yet. Fails with the reason when the machine does not let us build them (not
    /// root): a test that needs them never passes without having run.
    pub fn new() -> Self {
        // SAFETY: geteuid(2) cannot fail.
        assert_eq!(
            unsafe { libc::geteuid() },
            0,
            "building network namespaces needs root; this test cannot run as another user"
        );
        Self { names: Vec::new() }
    }

    /// The namespace name of `role` for this test process.
    pub fn name(&self, role: &str) -> String {
        format!("ps-{role}-{}", std::process::id())
    }

    /// Make the host `role` with its loopback up; returns its namespace name.
    pub fn add(&mut self, role: &str) -> String {
        let name = self.name(role);
        ip(&["netns", "add", &name]);
        self.names.push(name.clone());
        ip(&["-n", &name, "link", "set", "lo", "up"]);
        name
    }

    /// Join hosts `a` and `b` by a veth pair named `a_dev`/`b_dev` (each under 16
    /// characters), with the addresses (CIDR) given. Made in `a`, the far end moved to `b`.
    pub fn link(a: &str, a_dev: &str, a_addr: &str, b: &str, b_dev: &str, b_addr: &str) {
        ip(&[
            "-n", a, "link", "add", a_dev, "type", "veth", "peer", "name", b_dev,
        ]);
        ip(&["-n", a, "link", "set", b_dev, "netns", b]);
        ip(&["-n", a, "addr", "add", a_addr, "dev", a_dev]);
        ip(&["-n", b, "addr", "add", b_addr, "dev", b_dev]);
        ip(&["-n", a, "link", "set", a_dev, "up"]);
        ip(&["-n", b, "link", "set", b_dev, "up"]);
    }

    /// Whether a namespace of that name still exists.
    pub fn exists(name: &str) -> bool {
        let list = Command::new("ip").args(["netns", "list"]).output().unwrap();
        String::from_utf8_lossy(&list.stdout)
            .split_whitespace()
            .any(|word| word == name)
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for name in &self.names {
            let _ = Command::new("ip").args(["netns", "del", name]).output();
        }
    }
}

/// A program started in host `ns`.
pub fn in_host(ns: &str, exe: &Path) -> Command {
    let mut command = Command::new("ip");
    command.args(["netns", "exec", ns]).arg(exe);
    command
}
