use clap::Parser;

fn main() {
    let cli = fivefold::cli::Cli::parse();
    if let Err(e) = fivefold::cli::main_with(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
