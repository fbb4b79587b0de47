//! The real Rerun receiver for the tests (`rerun --bind 127.0.0.1 --port P --save FILE` from the
//! `rerun-sdk` pip package) and a reader of what it saved. Shared by the record and render
//! tests (`#[path]`), so each uses part of it.
#![allow(dead_code)]

use rerun::external::arrow::array::Array as _;
use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};
use std::collections::BTreeMap;
use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// The SDK's version, which the receiver must have.
pub const VERSION: &str = "0.36.3";

/// What one entity holds across the file.
#[derive(Debug, Default)]
pub struct EntityLog {
    /// Instances per row of each component, in row order.
    pub counts: BTreeMap<String, Vec<usize>>,
    /// `step` values of the rows (of the chunks that have that timeline).
    pub steps: Vec<i64>,
    pub timelines: std::collections::BTreeSet<String>,
}

pub fn read_back(path: &Path) -> BTreeMap<String, EntityLog> {
    let file = std::fs::File::open(path).expect("open rrd");
    let mut out: BTreeMap<String, EntityLog> = BTreeMap::new();
    let mut messages = 0;
    for msg in DecoderApp::decode_lazy(std::io::BufReader::new(file)) {
        let msg = msg.expect("decode rrd message");
        messages += 1;
        let LogMsg::ArrowMsg(_, arrow) = msg else {
            continue;
        };
        let chunk = Chunk::from_arrow_msg(&arrow).expect("chunk from arrow message");
        let e = out.entry(chunk.entity_path().to_string()).or_default();
        for (name, col) in chunk.timelines() {
            e.timelines.insert(name.to_string());
            if name.as_str() == "step" {
                e.steps.extend_from_slice(col.times_raw());
            }
        }
        let descs: Vec<_> = chunk
            .components()
            .component_descriptors()
            .cloned()
            .collect();
        for d in descs {
            let arr = chunk
                .components()
                .get_array(d.component)
                .expect("component array");
            let counts = e.counts.entry(d.component.to_string()).or_default();
            for row in 0..arr.len() {
                counts.push(if arr.is_null(row) {
                    0
                } else {
                    arr.value_length(row) as usize
                });
            }
        }
    }
    assert!(messages > 0, "{}: no messages", path.display());
    out
}

/// The `rerun` executable of the SDK's version, or `None` (with the reason printed) when it is
/// missing outside CI. Under `CI=true` a missing receiver is a failure, never a silent pass.
pub fn rerun_exe() -> Option<PathBuf> {
    let found = Command::new("rerun")
        .arg("--version")
        .stdin(Stdio::null())
        .output();
    let why = match found {
        Ok(o) if o.status.success() => {
            let v = String::from_utf8_lossy(&o.stdout).to_string();
            if v.contains(&format!(" {VERSION} ")) {
                return Some(PathBuf::from("rerun"));
            }
            format!("`rerun --version` says {:?}, not {VERSION}", v.trim())
        }
        Ok(o) => format!("`rerun --version` failed ({})", o.status),
        Err(e) => format!("no `rerun` executable on PATH ({e})"),
    };
    let hint = format!("install it with `pip install rerun-sdk=={VERSION}`");
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("CI=true and the Rerun receiver is missing: {why}; {hint}");
    }
    eprintln!("skipped: {why}; {hint}");
    None
}

/// A free loopback port (bound and released).
pub fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind a loopback port");
    l.local_addr().unwrap().port()
}

/// `rerun --bind 127.0.0.1 --port P --save FILE`, in its own process group.
pub struct Receiver {
    child: Option<Child>,
    pub port: u16,
    pub file: PathBuf,
}

impl Receiver {
    pub fn start(exe: &Path, dir: &Path) -> Receiver {
        let port = free_port();
        let file = dir.join("received.rrd");
        let log = std::fs::File::create(dir.join("receiver.log")).unwrap();
        let child = Command::new(exe)
            .args(["--bind", "127.0.0.1", "--port", &port.to_string(), "--save"])
            .arg(&file)
            .stdin(Stdio::null())
            .stdout(log.try_clone().unwrap())
            .stderr(log)
            .process_group(0)
            .spawn()
            .expect("start the Rerun receiver");
        let r = Receiver {
            child: Some(child),
            port,
            file,
        };
        let t0 = Instant::now();
        while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
            assert!(
                t0.elapsed() < Duration::from_secs(30),
                "the receiver did not listen on 127.0.0.1:{port} within 30 s"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        r
    }

    pub fn url(&self) -> String {
        format!("rerun+http://127.0.0.1:{}/proxy", self.port)
    }

    /// Waits until the received file stops growing (at most `within`).
    pub fn settle(&self, within: Duration) {
        let t0 = Instant::now();
        let mut last = (u64::MAX, Instant::now());
        while t0.elapsed() < within {
            let len = std::fs::metadata(&self.file).map_or(0, |m| m.len());
            if len != last.0 {
                last = (len, Instant::now());
            } else if len > 0 && last.1.elapsed() > Duration::from_millis(1500) {
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Stops the receiver (SIGINT to its group, SIGKILL after 10 s).
    pub fn stop(&mut self) {
        let Some(mut child) = self.child.take() else {
            return;
        };
        let pgid = child.id() as i32;
        unsafe { libc::kill(-pgid, libc::SIGINT) };
        let t0 = Instant::now();
        while child.try_wait().ok().flatten().is_none() {
            if t0.elapsed() > Duration::from_secs(10) {
                unsafe { libc::kill(-pgid, libc::SIGKILL) };
                let _ = child.wait();
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        // The viewer process the launcher started shares the group.
        unsafe { libc::kill(-pgid, libc::SIGKILL) };
    }

    /// Waits for the data to land, stops the receiver and reads what it saved.
    pub fn read(&mut self) -> BTreeMap<String, EntityLog> {
        self.settle(Duration::from_secs(30));
        self.stop();
        read_back(&self.file)
    }
}

impl Drop for Receiver {
    fn drop(&mut self) {
        if let Some(c) = &self.child {
            unsafe { libc::kill(-(c.id() as i32), libc::SIGKILL) };
        }
        if let Some(mut c) = self.child.take() {
            let _ = c.wait();
        }
    }
}

/// The number of distinct `step` values an entity was logged at.
pub fn distinct_steps(e: &EntityLog) -> usize {
    let mut s = e.steps.clone();
    s.sort_unstable();
    s.dedup();
    s.len()
}
