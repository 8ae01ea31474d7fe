//! `ecodrive`: the command line of the ecodrive project.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;
mod io;
mod paper;
mod plot;
mod train;

#[derive(Parser)]
#[command(
    name = "ecodrive",
    version,
    about = "Eco-driving at a signalized intersection: simulate, measure, compare."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the world (and the ego, given a scenario) and write its trajectory as CSV.
    Simulate(cmd::simulate::Args),
    /// Render what the ego's camera sees along a run: frames, network inputs, contact sheet.
    Camera(cmd::camera::Args),
    /// Energy of a speed trace (CSV rows `t,v`) under VT-CPEM for the 2013 Leaf.
    Energy(cmd::energy::Args),
    /// The paper's experiment: every (scenario, policy, seed), then tables and plots.
    Eval(cmd::eval::Args),
    /// The energy-time front: IDM, GBTPA and the oracle at several time prices, trained
    /// networks; one PNG and a table.
    Front(cmd::front::Args),
    /// Train the hybrid agent's network (Dueling DQN, prioritized replay) on the camera.
    Train(cmd::train::Args),
    /// Write a run's trained network as policy.safetensors + manifest.json.
    Export(cmd::export::Args),
    /// One network whose parameters are the mean of several snapshots' of one run.
    Average(cmd::combine::AverageArgs),
    /// An ensemble of trained networks (of several runs) acting on their mean Q-values.
    Ensemble(cmd::combine::Args),
    /// A trained network driving one run greedily: per decision its Q-values, the reward's
    /// terms and the discounted return that followed, as CSV.
    Qvalues(cmd::qvalues::Args),
    /// The trainer's speed: env steps/s with the camera, learner updates/s, conv GFLOP/s.
    Bench(cmd::bench::Args),
}

fn run() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Simulate(args) => cmd::simulate::run(args),
        Command::Camera(args) => cmd::camera::run(args),
        Command::Energy(args) => cmd::energy::run(args),
        Command::Eval(args) => cmd::eval::run(args),
        Command::Front(args) => cmd::front::run(args),
        Command::Train(args) => cmd::train::run(args),
        Command::Export(args) => cmd::export::run(args),
        Command::Average(args) => cmd::combine::run_average(args),
        Command::Ensemble(args) => cmd::combine::run_ensemble(args),
        Command::Qvalues(args) => cmd::qvalues::run(args),
        Command::Bench(args) => cmd::bench::run(args),
    }
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
