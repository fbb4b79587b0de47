//! Live logging: the smoke scene streamed to the real receiver (`rerun --port P --save FILE`
//! from the `rerun-sdk` pip package), an unreachable URL, a viewer that goes away, and a viewer
//! that never reads (the run must not wait for it).
//!
//! Tests that need the `rerun` executable fail when `CI=true` and it is missing, and skip with a
//! printed reason elsewhere. All traffic stays on 127.0.0.1.

use super::receiver::{Receiver, distinct_steps, free_port, read_back, rerun_exe};
use super::{row, snapshot};
use fivefold::observe::StageKind;
use fivefold::record::live::{Live, LiveEvent, LiveOptions, LiveTarget};
use fivefold::record::{RecordOptions, Recorder};
use std::io::{BufRead as _, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_fivefold");

/// Rows of `timeseries.csv` (header left out).
fn csv_rows(dir: &Path) -> usize {
    let text = std::fs::read_to_string(dir.join("timeseries.csv")).expect("timeseries.csv");
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .count()
}

fn smoke_run(out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(BIN)
        .args(["run", "configs/smoke.toml", "--steps", "300", "--quiet"])
        .arg("--out")
        .arg(out)
        .args(["--rerun-every", "100"])
        .args(extra)
        .env_remove("RERUN")
        .stdin(Stdio::null())
        .output()
        .expect("run fivefold")
}

const ENTITIES: [&str; 10] = [
    "/grains",
    "/walls",
    "/network/strong",
    "/network/weak",
    "/box",
    "/series/p_wall",
    "/series/mu_eff",
    "/series/kinetic_energy",
    "/series/coordination",
    "/log",
];

#[test]
fn smoke_run_streams_to_the_receiver_as_to_the_file() {
    let Some(exe) = rerun_exe() else { return };
    let dir = tempfile::tempdir().unwrap();
    let mut recv = Receiver::start(&exe, dir.path());
    let file = dir.path().join("smoke.rrd");
    let out = dir.path().join("out");
    let url = recv.url();
    let o = smoke_run(
        &out,
        &["--rerun-connect", &url, "--rerun", file.to_str().unwrap()],
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    eprintln!("{stderr}");
    assert!(o.status.success(), "run failed: {stderr}");
    assert!(stderr.contains(&format!("Rerun: streaming live to {url}")));
    assert!(out.join("summary.txt").exists());

    let live = recv.read();
    let saved = read_back(&file);
    let rows = csv_rows(&out);
    assert!(
        rows >= 6,
        "300 steps every 50 give at least 6 rows, got {rows}"
    );
    for e in ENTITIES {
        assert!(
            live.contains_key(e),
            "live stream lacks {e}: {:?}",
            live.keys()
        );
    }
    // 300 steps, a frame every 100: steps 0, 100, 200, 300.
    assert_eq!(distinct_steps(&live["/grains"]), 4);
    let n = live["/grains"].counts["Points3D:positions"].clone();
    assert_eq!(n.len(), 4, "four frames of grains");
    assert!(n.iter().all(|&k| k == 1100), "1100 grains per frame: {n:?}");
    for e in ["/series/p_wall", "/series/mu_eff", "/series/kinetic_energy"] {
        assert_eq!(live[e].counts["Scalars:scalars"].len(), rows, "{e}");
        assert_eq!(distinct_steps(&live[e]), rows, "{e}");
    }
    // The live stream carries what the file carries.
    for (name, f) in &saved {
        if name.starts_with("/__") {
            continue;
        }
        let l = live
            .get(name)
            .unwrap_or_else(|| panic!("{name} in the file, not live"));
        assert_eq!(l.counts, f.counts, "{name}: instance counts differ");
        let (mut a, mut b) = (l.steps.clone(), f.steps.clone());
        a.sort_unstable();
        b.sort_unstable();
        assert_eq!(a, b, "{name}: steps differ");
        assert_eq!(l.timelines, f.timelines, "{name}");
    }
}

#[test]
fn live_only_stream_reaches_the_receiver() {
    let Some(exe) = rerun_exe() else { return };
    let dir = tempfile::tempdir().unwrap();
    let mut recv = Receiver::start(&exe, dir.path());
    let out = dir.path().join("out");
    let o = smoke_run(&out, &["--rerun-connect", &recv.url()]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "run failed: {stderr}");
    assert!(
        stderr.contains("messages sent, 0 frames left out"),
        "{stderr}"
    );
    let live = recv.read();
    assert_eq!(distinct_steps(&live["/grains"]), 4);
    assert_eq!(
        live["/series/p_wall"].counts["Scalars:scalars"].len(),
        csv_rows(&out)
    );
}

#[test]
fn unreachable_url_is_one_line_and_the_run_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let file = dir.path().join("also.rrd");
    let url = format!("rerun+http://127.0.0.1:{}/proxy", free_port());
    let t0 = Instant::now();
    let o = smoke_run(
        &out,
        &["--rerun-connect", &url, "--rerun", file.to_str().unwrap()],
    );
    let stderr = String::from_utf8_lossy(&o.stderr);
    eprintln!("{stderr}");
    assert!(o.status.success(), "run failed: {stderr}");
    for f in ["summary.txt", "timeseries.csv", "checkpoint.bin"] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    assert!(file.exists(), "the file recording is still written");
    let about: Vec<&str> = stderr.lines().filter(|l| l.contains(&url)).collect();
    assert_eq!(about.len(), 1, "one line about the viewer: {about:?}");
    assert!(about[0].contains("no viewer at"), "{}", about[0]);
    assert!(
        t0.elapsed() < Duration::from_secs(120),
        "the run waited for the viewer"
    );

    // Without a file: the run alone, the same one line.
    let out2 = dir.path().join("out2");
    let o = smoke_run(&out2, &["--rerun-connect", &url]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "run failed: {stderr}");
    assert!(out2.join("summary.txt").exists());
    assert_eq!(stderr.lines().filter(|l| l.contains(&url)).count(), 1);
}

#[test]
fn malformed_url_is_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = smoke_run(&out, &["--rerun-connect", "http://127.0.0.1:1/not-a-proxy"]);
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains("--rerun-connect"), "{stderr}");
    assert!(!out.join("summary.txt").exists());
}

#[test]
fn spawn_without_a_viewer_says_how_to_install_one() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    // A PATH without `rerun` on it.
    let o = Command::new(BIN)
        .args(["run", "configs/smoke.toml", "--steps", "100", "--quiet"])
        .arg("--out")
        .arg(&out)
        .args(["--rerun-spawn", &free_port().to_string()])
        .env("PATH", dir.path())
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    assert!(out.join("summary.txt").exists());
    let lines: Vec<&str> = stderr.lines().filter(|l| l.contains("viewer")).collect();
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(
        lines[0].contains("pip install rerun-sdk==0.36.3"),
        "{}",
        lines[0]
    );
}

#[test]
fn spawn_starts_the_installed_viewer() {
    let Some(_) = rerun_exe() else { return };
    let dir = tempfile::tempdir().unwrap();
    // The viewer `spawn` starts is a `rerun` that saves instead of opening a window (there is no
    // display here); it records its pid for the cleanup.
    let bin = dir.path().join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let real = String::from_utf8(
        Command::new("sh")
            .args(["-c", "command -v rerun"])
            .output()
            .unwrap()
            .stdout,
    )
    .unwrap();
    let saved = dir.path().join("spawned.rrd");
    let pid = dir.path().join("spawned.pid");
    let script = format!(
        "#!/bin/sh\nif [ \"$1\" = --version ]; then exec {real} --version; fi\n\
         port=9876\nfor a in \"$@\"; do case \"$a\" in --port=*) port=\"${{a#--port=}}\";; esac; done\n\
         echo $$ > {pid}\nexec {real} --bind 127.0.0.1 --port \"$port\" --save {saved} >/dev/null 2>&1\n",
        real = real.trim(),
        pid = pid.display(),
        saved = saved.display()
    );
    let wrapper = bin.join("rerun");
    std::fs::write(&wrapper, script).unwrap();
    std::fs::set_permissions(
        &wrapper,
        std::os::unix::fs::PermissionsExt::from_mode(0o755),
    )
    .unwrap();
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let port = free_port();
    let out = dir.path().join("out");
    let o = Command::new(BIN)
        .args(["run", "configs/smoke.toml", "--steps", "100", "--quiet"])
        .arg("--out")
        .arg(&out)
        .args(["--rerun-every", "50", "--rerun-spawn", &port.to_string()])
        .env("PATH", &path)
        .env_remove("CI")
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    let kill = || {
        if let Ok(p) = std::fs::read_to_string(&pid)
            && let Ok(p) = p.trim().parse::<i32>()
        {
            unsafe { libc::kill(p, libc::SIGKILL) };
        }
    };
    if !o.status.success() {
        kill();
        panic!("run failed: {stderr}");
    }
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    assert!(
        stderr.contains(&format!("streaming live to {url}")),
        "{stderr}"
    );
    // Wait for the spawned receiver's file to settle, then stop it and read it.
    let t0 = Instant::now();
    let mut last = (0, Instant::now());
    while t0.elapsed() < Duration::from_secs(30) {
        let len = std::fs::metadata(&saved).map_or(0, |m| m.len());
        if len != last.0 {
            last = (len, Instant::now());
        } else if len > 0 && last.1.elapsed() > Duration::from_millis(1500) {
            break;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    kill();
    let live = read_back(&saved);
    assert_eq!(distinct_steps(&live["/grains"]), 3, "frames at 0, 50, 100");
}

#[test]
fn viewer_that_goes_away_never_stops_the_run() {
    let Some(exe) = rerun_exe() else { return };
    let dir = tempfile::tempdir().unwrap();
    let mut recv = Receiver::start(&exe, dir.path());
    let out = dir.path().join("out");
    let url = recv.url();
    let mut child = Command::new(BIN)
        .args(["run", "configs/smoke.toml", "--steps", "10000", "--quiet"])
        .arg("--out")
        .arg(&out)
        .args(["--rerun-every", "10", "--rerun-connect", &url])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let mut seen = Vec::new();
    for l in lines.by_ref() {
        let l = l.unwrap();
        let started = l.contains("streaming live");
        seen.push(l);
        if started {
            break;
        }
    }
    assert!(
        seen.last().is_some_and(|l| l.contains("streaming live")),
        "{seen:?}"
    );
    // Let some frames go, then take the viewer away.
    std::thread::sleep(Duration::from_millis(500));
    recv.stop();
    seen.extend(lines.map_while(Result::ok));
    let status = child.wait().unwrap();
    let all = seen.join("\n");
    eprintln!("{all}");
    assert!(status.success(), "the run stopped: {all}");
    assert!(out.join("summary.txt").exists());
    let gone = seen.iter().filter(|l| l.contains("went away")).count();
    let summary = all.contains("steps 10000");
    assert!(summary, "the run did all its steps: {all}");
    assert!(gone <= 1, "said at most once: {all}");
    if gone == 0 {
        // Only when the run ended before the disconnect was noticed.
        assert!(all.contains("0 messages dropped"), "{all}");
    }
}

/// A port that accepts connections and never reads: the gRPC client connects, then its
/// writes back up. Logging must go on at full speed, leaving frames out of the live stream.
#[test]
fn viewer_that_never_reads_costs_frames_not_time() {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let held = std::thread::spawn(move || {
        let mut conns = Vec::new();
        listener.set_nonblocking(true).unwrap();
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(20) {
            if let Ok((c, _)) = listener.accept() {
                conns.push(c);
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    });
    let opts = LiveOptions {
        buffer_bytes: 256 * 1024,
        flush_timeout: Duration::from_secs(1),
        ..LiveOptions::new(LiveTarget::Connect(Some(format!(
            "rerun+http://127.0.0.1:{port}/proxy"
        ))))
    };
    let (live, ev) = Live::open(&opts, None).expect("the port answers");
    assert!(matches!(ev, LiveEvent::Connected { .. }));
    let mut rec = Recorder::live_only(live);
    let opts = RecordOptions::default();
    let t0 = Instant::now();
    let frames = 400u64;
    for k in 0..frames {
        rec.log_snapshot(&snapshot(k * 10, k + 1), &opts).unwrap();
        rec.log_series(&row(k * 10, StageKind::Shear)).unwrap();
        // A run logs between steps, not in a burst: the batcher sends a few frames a message.
        std::thread::sleep(Duration::from_millis(5));
    }
    let logging = t0.elapsed();
    let events = rec.take_events();
    let stats = rec.live().unwrap().stats();
    let t1 = Instant::now();
    let done = rec.finish().unwrap();
    let closing = t1.elapsed();
    eprintln!("logging {logging:?}, closing {closing:?}, {stats:?}, {events:?} {done:?}");
    assert!(
        logging < Duration::from_secs(12),
        "logging waited: {logging:?}"
    );
    assert!(
        closing < Duration::from_secs(5),
        "closing waited past its timeout: {closing:?}"
    );
    assert!(stats.frames_dropped > 0, "frames were left out: {stats:?}");
    assert!(stats.frames_dropped < frames);
    let congested = events
        .iter()
        .chain(&done.events)
        .filter(|e| matches!(e, LiveEvent::Congested { .. }))
        .count();
    assert_eq!(congested, 1, "said once: {events:?}");
    assert!(
        done.events
            .iter()
            .any(|e| matches!(e, LiveEvent::Unsent { messages, .. } if *messages > 0)),
        "closing says what it gave up on: {:?}",
        done.events
    );
    drop(held);
}
