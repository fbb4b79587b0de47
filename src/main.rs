use clap::Parser;

fn main() {
    // Mesa's loaders complain on every adapter probe when XDG_RUNTIME_DIR is missing (headless
    // machines, CI); give them a private one before any thread starts.
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let dir =
            std::env::temp_dir().join(format!("fivefold-runtime-{}", unsafe { libc::getuid() }));
        if std::fs::create_dir_all(&dir).is_ok() {
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
            }
            // SAFETY (getuid above: no preconditions): called first thing in main, before any
            // other thread exists.
            unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
        }
    }
    let cli = fivefold::cmd::Cli::parse();
    if let Err(e) = fivefold::cmd::main_with(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
