use clap::Parser;

fn main() {
    aggrevated::process::keep_freed_memory();
    aggrevated::process::end_quietly_on_closed_pipe();
    let cli = aggrevated::cli::Cli::parse();
    if let Err(e) = aggrevated::cli::run(cli) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
