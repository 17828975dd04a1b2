//! `stack-services --prefix P [--list]`: the iceoryx2 services (`heli/<P>/...`) and nodes (`<P>.*`) of
//! run P still registered, found through iceoryx2's configuration (`ipc_types::services::registered`).
//! Prints `services<TAB>N` and `nodes<TAB>M` (run.sh's `left-behind.tsv` lines), and with `--list` the
//! names. Exit status 0 (2 for bad usage).

use clap::Parser;

#[derive(Parser)]
#[command(
    name = "stack-services",
    about = "iceoryx2 services and nodes of a run still registered"
)]
struct Args {
    /// Run prefix.
    #[arg(long)]
    prefix: String,
    /// Also list the names.
    #[arg(long)]
    list: bool,
}

fn main() {
    let a = Args::parse();
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    let (services, nodes) = ipc_types::services::registered(&a.prefix);
    println!("services\t{}", services.len());
    println!("nodes\t{}", nodes.len());
    if a.list {
        for n in services.iter().chain(&nodes) {
            println!("{n}");
        }
    }
}
