//! The three commands as a stand-alone binary, until (and besides) the `tagalong` CLI wiring:
//! `cargo run -p tagalong-vision --example vision_cli -- detect IMAGES… --out DIR`.

use clap::{Parser, Subcommand};
use tagalong_vision::{DetectArgs, ModelsFetchArgs, TrackImagesArgs};

#[derive(Parser)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    Detect(DetectArgs),
    Track(TrackImagesArgs),
    ModelsFetch(ModelsFetchArgs),
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Detect(a) => tagalong_vision::run_detect(&a),
        Command::Track(a) => tagalong_vision::run_track_images(&a),
        Command::ModelsFetch(a) => tagalong_vision::run_models_fetch(&a),
    }
}
