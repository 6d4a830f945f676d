//! The ROS 2 parts of the harness: a ROS domain id per test run, the Eclipse Cyclone
//! DDS stand-in for the base (`fake_tiago_base_ros2.py`, in the venv of
//! `scripts/install-cyclonedds.sh`) and the bridge started with `--ros-version 2`.
//!
//! All DDS traffic stays on loopback, by unicast discovery on both sides: the bridge
//! runs with `ros2.interfaces = ["127.0.0.1"]` (RustDDS then joins and sends no
//! multicast, advertises only 127.0.0.1 and announces itself to this host's
//! well-known RTPS discovery ports), Cyclone with `127.0.0.1` as its only interface
//! and peer and `AllowMulticast` false.

use super::{Bridge, FakeBase, repo, scratch};
use std::path::{Path, PathBuf};
use std::process::Command;

/// Installs the Cyclone DDS venv when missing; returns its python.
pub fn ensure_cyclonedds() -> PathBuf {
    let status = Command::new("bash")
        .arg(repo().join("scripts/install-cyclonedds.sh"))
        .status()
        .expect("run scripts/install-cyclonedds.sh");
    assert!(
        status.success(),
        "scripts/install-cyclonedds.sh failed: {status}"
    );
    std::env::var_os("BASEPUSH_DDS_VENV")
        .map_or_else(|| repo().join("bridge/.venv-dds"), PathBuf::from)
        .join("bin/python")
}

/// The DDS side of one test: its domain, scratch directory and Cyclone configuration.
pub struct DdsEnv {
    pub domain: u16,
    pub home: PathBuf,
    pub python: PathBuf,
    cyclone_xml: PathBuf,
}

impl DdsEnv {
    /// A domain id for this test run and `slot` (0..8): 8·(pid mod 25) + slot, so
    /// concurrent runs on one machine are apart (ids 0..=199, all valid).
    pub fn new(name: &str, slot: u16) -> Self {
        let python = ensure_cyclonedds();
        let home = scratch(name);
        let domain = 8 * (std::process::id() % 25) as u16 + slot;
        let cyclone_xml = home.join("cyclonedds.xml");
        std::fs::write(
            &cyclone_xml,
            "<CycloneDDS><Domain Id=\"any\"><General>\
             <Interfaces><NetworkInterface address=\"127.0.0.1\"/></Interfaces>\
             <AllowMulticast>false</AllowMulticast></General>\
             <Discovery><ParticipantIndex>auto</ParticipantIndex>\
             <MaxAutoParticipantIndex>40</MaxAutoParticipantIndex>\
             <Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery>\
             </Domain></CycloneDDS>\n",
        )
        .expect("write the Cyclone DDS configuration");
        Self {
            domain,
            home,
            python,
            cyclone_xml,
        }
    }

    /// The Cyclone DDS environment (loopback discovery) for a process of this test.
    pub fn apply(&self, cmd: &mut Command) {
        cmd.env(
            "CYCLONEDDS_URI",
            format!("file://{}", self.cyclone_xml.display()),
        )
        .env("PYTHONUNBUFFERED", "1");
    }

    /// The Cyclone DDS base on `cmd_topic`, with `extra` arguments.
    pub fn start_base(&self, cmd_topic: &str, extra: &[&str]) -> FakeBase {
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fake_tiago_base_ros2.py");
        let mut cmd = Command::new(&self.python);
        cmd.arg(script)
            .arg("--domain")
            .arg(self.domain.to_string())
            .arg("--cmd-topic")
            .arg(cmd_topic)
            .args(extra);
        self.apply(&mut cmd);
        FakeBase::spawn(cmd, &self.home)
    }

    /// The bridge over ROS 2 on this domain.
    pub fn start_bridge(&self, prefix: &str, command_timeout_s: f64, extra: &[&str]) -> Bridge {
        self.start_bridge_edited(prefix, command_timeout_s, &[], extra)
    }

    /// The configuration edit that keeps the bridge's DDS on loopback.
    pub const LOOPBACK: (&'static str, &'static str) =
        ("interfaces = []", "interfaces = [\"127.0.0.1\"]");

    /// The bridge over ROS 2 on this domain, on loopback, with `edits` to the
    /// shipped config.
    pub fn start_bridge_edited(
        &self,
        prefix: &str,
        command_timeout_s: f64,
        edits: &[(&str, &str)],
        extra: &[&str],
    ) -> Bridge {
        let mut args = vec![
            "--ros-version".to_string(),
            "2".into(),
            "--domain-id".into(),
            self.domain.to_string(),
        ];
        args.extend(extra.iter().map(|s| s.to_string()));
        let mut edits = edits.to_vec();
        edits.push(Self::LOOPBACK);
        Bridge::spawn(
            &self.home,
            prefix,
            command_timeout_s,
            &edits,
            &args,
            |cmd| {
                cmd.env("RUST_LOG", "info");
            },
        )
    }
}

/// The local addresses of process `pid`'s UDP sockets (from `/proc/net/udp`, matched
/// by the socket inodes among its file descriptors).
pub fn udp_local_addrs(pid: u32) -> Vec<std::net::SocketAddrV4> {
    let mut inodes = Vec::new();
    for fd in std::fs::read_dir(format!("/proc/{pid}/fd")).expect("the process's fds") {
        let Ok(link) = std::fs::read_link(fd.expect("fd entry").path()) else {
            continue;
        };
        let l = link.to_string_lossy();
        if let Some(ino) = l.strip_prefix("socket:[").and_then(|r| r.strip_suffix(']')) {
            inodes.push(ino.to_string());
        }
    }
    let table = std::fs::read_to_string("/proc/net/udp").expect("/proc/net/udp");
    table
        .lines()
        .skip(1)
        .filter_map(|line| {
            let f: Vec<&str> = line.split_whitespace().collect();
            if f.len() < 10 || !inodes.iter().any(|i| i == f[9]) {
                return None;
            }
            let (ip, port) = f[1].split_once(':')?;
            // The kernel prints the address as a host-order (little-endian) hex word.
            let ip = u32::from_str_radix(ip, 16).ok()?;
            let port = u16::from_str_radix(port, 16).ok()?;
            Some(std::net::SocketAddrV4::new(
                std::net::Ipv4Addr::from(ip.swap_bytes()),
                port,
            ))
        })
        .collect()
}

/// Interfaces other than loopback that joined the RTPS multicast group 239.255.0.1
/// (from `/proc/net/igmp`).
pub fn rtps_multicast_members() -> Vec<String> {
    let text = std::fs::read_to_string("/proc/net/igmp").expect("/proc/net/igmp");
    let mut device = String::new();
    let mut out = Vec::new();
    for line in text.lines().skip(1) {
        if !line.starts_with('\t') {
            // "<idx>\t<device> : ..."
            device = line
                .split_whitespace()
                .nth(1)
                .unwrap_or_default()
                .to_string();
        } else if line.trim_start().starts_with("0100FFEF") && device != "lo" {
            out.push(device.clone());
        }
    }
    out
}
