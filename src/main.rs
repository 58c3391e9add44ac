use clap::Parser;

fn main() {
    let cli = aggrevated::cli::Cli::parse();
    if let Err(e) = aggrevated::cli::run(cli) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
