//! CPU time of this process's threads, read from the scheduler (Linux `/proc`): what the
//! window's pictures cost the simulation, and what the benchmarks report beside wall time;
//! and the process's peak resident memory.

use std::path::Path;

/// This process's threads, one directory each.
pub const OWN_THREADS: &str = "/proc/self/task";

/// Sum of the run times in ns (first field of `schedstat`) of the threads listed under `tasks`
/// (one directory each, with `comm` and `schedstat`), leaving out those whose name starts
/// with `skip`; None where the listing or a time cannot be read, or where no thread has a
/// time (a kernel without scheduler statistics).
pub fn threads_cpu_ns(tasks: &Path, skip: Option<&str>) -> Option<u64> {
    let mut total = 0u64;
    // Threads not left out by name, and those of them whose time was read.
    let (mut counted, mut read) = (0usize, 0usize);
    for task in std::fs::read_dir(tasks).ok()? {
        let dir = task.ok()?.path();
        // A thread may end between the listing and the reads: it is left out.
        if let Some(skip) = skip {
            let Ok(name) = std::fs::read_to_string(dir.join("comm")) else {
                continue;
            };
            if name.starts_with(skip) {
                continue;
            }
        }
        counted += 1;
        let Ok(stat) = std::fs::read_to_string(dir.join("schedstat")) else {
            continue;
        };
        total += stat.split_whitespace().next()?.parse::<u64>().ok()?;
        read += 1;
    }
    (read > 0 || counted == 0).then_some(total)
}

/// CPU time of all this process's threads so far, in ns.
pub fn process_cpu_ns() -> Option<u64> {
    threads_cpu_ns(Path::new(OWN_THREADS), None)
}

/// Peak resident memory of this process, from /proc (Linux), in MiB.
pub fn peak_memory_mib() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    const SIM: &str = "fivefold-sim";

    #[test]
    fn thread_times_leave_out_the_simulation() {
        let root = std::env::temp_dir().join(format!("fivefold-tasks-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        for (tid, name, ns) in [
            (1, "fivefold", 3_000),
            (2, "fivefold-sim", 500_000),
            (3, "fivefold-sim-0", 700_000),
            (4, "llvmpipe-0", 40_000),
        ] {
            let d = root.join(tid.to_string());
            std::fs::create_dir_all(&d).unwrap();
            std::fs::write(d.join("comm"), format!("{name}\n")).unwrap();
            std::fs::write(d.join("schedstat"), format!("{ns} 17 99\n")).unwrap();
        }
        // A thread that ended between the listing and the reads.
        std::fs::create_dir_all(root.join("5")).unwrap();
        assert_eq!(threads_cpu_ns(&root, Some(SIM)), Some(43_000));
        // No thread with a time (no scheduler statistics): nothing can be said.
        let bare = root.join("bare");
        std::fs::create_dir_all(bare.join("9")).unwrap();
        std::fs::write(bare.join("9").join("comm"), "fivefold\n").unwrap();
        assert_eq!(threads_cpu_ns(&bare, Some(SIM)), None);
        std::fs::remove_dir_all(&bare).unwrap();
        std::fs::write(root.join("4").join("schedstat"), "garbage").unwrap();
        assert_eq!(threads_cpu_ns(&root, Some(SIM)), None);
        std::fs::remove_dir_all(&root).unwrap();
        assert_eq!(threads_cpu_ns(&root, Some(SIM)), None);
    }

    #[test]
    fn live_thread_times_grow() {
        // This thread alone (other tests' threads come and go), through the real files.
        let root = std::env::temp_dir().join(format!("fivefold-self-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(&root).unwrap();
        #[cfg(unix)]
        std::os::unix::fs::symlink("/proc/thread-self", root.join("me")).unwrap();
        let Some(before) = threads_cpu_ns(&root, Some(SIM)).filter(|&t| t > 0) else {
            let _ = std::fs::remove_dir_all(&root);
            return; // no /proc: nothing to read
        };
        // Spin until this thread has run 50 ms more, however busy the machine.
        let deadline = Instant::now() + Duration::from_secs(60);
        let mut x = 0u64;
        let mut now = before;
        while now < before + 50_000_000 && Instant::now() < deadline {
            for _ in 0..10_000 {
                x = std::hint::black_box(x.wrapping_add(1));
            }
            now = threads_cpu_ns(&root, Some(SIM)).unwrap();
        }
        assert!(now >= before + 50_000_000, "{before} → {now} ns");
        // Under a simulation name the same thread is not the window's.
        let name = std::fs::read_to_string("/proc/thread-self/comm").unwrap_or_default();
        let _ = std::fs::write("/proc/thread-self/comm", "fivefold-sim-9");
        let skipped = threads_cpu_ns(&root, Some(SIM));
        let _ = std::fs::write("/proc/thread-self/comm", name.trim());
        std::fs::remove_dir_all(&root).unwrap();
        assert_eq!(skipped, Some(0));
    }
}
