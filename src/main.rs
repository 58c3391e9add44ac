use clap::Parser;

fn main() {
    aggrevated::malloc::keep_freed_memory();
    let cli = aggrevated::cli::Cli::parse();
    if let Err(e) = aggrevated::cli::run(cli) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
