//! `ecodrive camera --scenario C30S20 [--seed N] [--policy idm] [--every K] --out DIR`:
//! drives one run and writes what the ego's camera saw as PNGs: every K-th kept frame at
//! full size (`frame_NNNNN.png`), as the network gets it (`input_NNNNN.png`, 80x80, and
//! `stack_NNNNN.png`, the 4 stacked inputs oldest first), and one contact sheet of the
//! whole approach to the light (`approach.png`).

mod sheet;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, ensure};
use ecodrive_core::agent::STACK;
use ecodrive_core::agent::obs::Observer;
use ecodrive_core::camera::preprocess::INPUT_PLANE;
use ecodrive_core::camera::{Camera, HEIGHT, INPUT_SIZE, Input, Renderer, Scene, WIDTH};
use ecodrive_core::ego::sensors::perceive;
use ecodrive_core::world::{DT, EgoCommand, World};
use ecodrive_core::{Scenario, WorldConfig};

use crate::cmd::policies::{DriverArgs, make_policy, seeded};
use crate::cmd::simulate::load_config;
use crate::io::{png_rgb, write_atomic};
use sheet::Tile;

#[derive(clap::Args)]
pub struct Args {
    /// World configuration (TOML); none means the spec's defaults.
    #[arg(long)]
    config: Option<PathBuf>,
    /// The ego's entry, e.g. C30S20 (cycle second 30, 20 km/h).
    #[arg(long)]
    scenario: Scenario,
    /// Traffic seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[command(flatten)]
    driver: DriverArgs,
    /// Write the PNGs of every K-th kept frame (one is kept per decision, 0.08 s).
    #[arg(long, default_value_t = 25)]
    every: usize,
    /// Frames on the contact sheet, evenly spread over the approach.
    #[arg(long, default_value_t = 16)]
    tiles: usize,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
}

/// One kept frame of the approach, kept as its scene (small) and rendered at the end.
struct Snapshot {
    scene: Scene,
    label: String,
}

pub fn run(args: Args) -> Result<()> {
    ensure!(args.every >= 1, "--every must be at least 1");
    ensure!(
        (1..=64).contains(&args.tiles),
        "--tiles {} must be in 1..=64",
        args.tiles
    );
    let cfg = load_config(args.config.as_ref())?;
    let mut world = World::new(&cfg, Some(args.scenario.entry()), &mut seeded(args.seed))?;
    let mut policy = make_policy(args.driver.load()?, &cfg)?;
    while world.ego_vehicle().is_none() {
        ensure!(
            world.ego_run().is_none(),
            "the ego left the road before its first frame"
        );
        world.step(&EgoCommand::default());
    }
    let entry = world.step_count();
    // The agent's own observer: a frame kept at every decision, stacked as the network sees.
    let mut observer = Observer::new(None, true);
    let p = perceive(&world).context("the ego is not on the road at its entry")?;
    observer.observe(&world, &p)?;
    let (mut kept, mut written) = (0usize, 0usize);
    let mut approach = Vec::new();
    loop {
        let cam = observer.camera().context("the observer renders")?;
        if kept % args.every == 0 {
            write_frames(&args.out, kept, &observer)?;
            written += 1;
        }
        if let Some(s) = snapshot(&world, &cfg, cam, entry) {
            approach.push(s);
        }
        // Step until the next kept frame, or the end of the run.
        loop {
            if world.ego_run().is_none_or(|r| r.done()) || world.ego_vehicle().is_none() {
                return finish(&args, &approach, kept, written, &observer);
            }
            let cmd = policy.act(&world)?;
            world.step(&cmd);
            if let Some(p) = perceive(&world)
                && observer.observe(&world, &p)?.is_some()
            {
                break;
            }
        }
        kept += 1;
    }
}

/// The kept frame as a contact-sheet entry while the ego is still before (or just past)
/// the stop line.
fn snapshot(world: &World, cfg: &WorldConfig, cam: &Camera, entry: u64) -> Option<Snapshot> {
    let ego = world.ego_vehicle()?;
    let sl = cfg.road.stop_line;
    if ego.x > sl + 2.0 * cfg.road.vehicle_length {
        return None;
    }
    let t = (world.step_count() - entry) as f64 * DT;
    let label = format!(
        "t={t:.1}s d={:.0}m v={:.0}km/h",
        (sl - ego.x).max(0.0),
        ego.v * 3.6
    );
    Some(Snapshot {
        scene: cam.scene().clone(),
        label,
    })
}

fn finish(
    args: &Args,
    approach: &[Snapshot],
    kept: usize,
    written: usize,
    observer: &Observer,
) -> Result<()> {
    ensure!(
        !approach.is_empty(),
        "the run kept no frame before the stop line"
    );
    let n = args.tiles.min(approach.len());
    let mut renderer = Renderer::new();
    let tiles: Vec<Tile> = (0..n)
        .map(|k| {
            // Evenly spread, first and last included.
            let i = if n == 1 {
                0
            } else {
                k * (approach.len() - 1) / (n - 1)
            };
            let s = &approach[i];
            Tile {
                frame: Box::new(*renderer.render(&s.scene)),
                label: s.label.clone(),
                phase: s.scene.phase,
            }
        })
        .collect();
    let (w, h, rgb) = sheet::contact_sheet(&tiles);
    let sheet_path = args.out.join("approach.png");
    write_atomic(&sheet_path, &png_rgb(w, h, &rgb)?)?;
    println!(
        "{kept_all} frames kept ({rendered} rendered), {written} written to {out}, contact sheet {sheet} ({n} of {approach} approach frames)",
        kept_all = kept + 1,
        rendered = observer.camera().map_or(0, Camera::rendered),
        out = args.out.display(),
        sheet = sheet_path.display(),
        approach = approach.len(),
    );
    Ok(())
}

/// Interleaves a planar 3x80x80 input into RGB rows.
fn interleave(input: &Input) -> Vec<u8> {
    let mut rgb = vec![0; 3 * INPUT_PLANE];
    for (k, px) in rgb.chunks_exact_mut(3).enumerate() {
        for (c, v) in px.iter_mut().enumerate() {
            *v = input[c * INPUT_PLANE + k];
        }
    }
    rgb
}

fn write_frames(dir: &Path, k: usize, observer: &Observer) -> Result<()> {
    let cam = observer.camera().context("the observer renders")?;
    let stack = observer
        .obs()
        .and_then(|o| o.image.as_deref())
        .context("no camera stack yet")?;
    let frame = cam.frame().as_flattened();
    let (w, h) = (WIDTH as u32, HEIGHT as u32);
    write_atomic(
        &dir.join(format!("frame_{k:05}.png")),
        &png_rgb(w, h, frame)?,
    )?;
    let side = INPUT_SIZE as u32;
    write_atomic(
        &dir.join(format!("input_{k:05}.png")),
        &png_rgb(side, side, &interleave(cam.input()))?,
    )?;
    // The stack side by side, oldest on the left.
    let one = 3 * INPUT_PLANE;
    let frames: Vec<Vec<u8>> = stack
        .chunks_exact(one)
        .map(|f| {
            let mut input = [0u8; 3 * INPUT_PLANE];
            input.copy_from_slice(f);
            interleave(&input)
        })
        .collect();
    let row = 3 * INPUT_SIZE;
    let mut strip = Vec::with_capacity(STACK * one);
    for y in 0..INPUT_SIZE {
        for f in &frames {
            strip.extend_from_slice(&f[y * row..(y + 1) * row]);
        }
    }
    write_atomic(
        &dir.join(format!("stack_{k:05}.png")),
        &png_rgb(side * STACK as u32, side, &strip)?,
    )
}
