//! The inference forward pass ([`BatchNet`]): one observation (`simulate`, the page) and a
//! lockstep batch of 32 (`ecodrive eval`), for the shipped policy itself, freshly
//! initialised networks of its shape (`cpu`) and of the `vector` preset. `cargo bench -p ecodrive-core --features nn --bench network`.
//!
//! The observations are the camera's real stacks along a run (the first convolution
//! computes each distinct patch once, so noise images would time another workload).

use candle_core::{DType, Device};
use candle_nn::VarBuilder;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use ecodrive_core::agent::Obs;
use ecodrive_core::agent::obs::Observer;
use ecodrive_core::ego::sensors::perceive;
use ecodrive_core::network::{BatchNet, Preset, QNetwork, Weights};
use ecodrive_core::world::{EgoCommand, World};
use ecodrive_core::{Scenario, WorldConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// `n` observations a decision apart from the ego's entry in C30S20 (traffic seed 1), the
/// ego speeding up gently.
fn observations(n: usize, camera: bool) -> Vec<Obs> {
    let cfg = WorldConfig::default();
    let entry = "C30S20".parse::<Scenario>().map(|s| s.entry()).ok();
    let mut world = World::new(&cfg, entry, &mut ChaCha8Rng::seed_from_u64(1)).expect("world");
    while world.ego_vehicle().is_none() {
        world.step(&EgoCommand::default());
    }
    let drive = EgoCommand {
        accel: 0.3,
        ..EgoCommand::default()
    };
    let mut observer = Observer::new(None, camera);
    let mut obs = Vec::with_capacity(n);
    while obs.len() < n {
        let p = perceive(&world).expect("the ego is on the road");
        if let Some(o) = observer.observe(&world, &p).expect("observe") {
            obs.push(o.clone());
        }
        world.step(&drive);
    }
    obs
}

/// The shipped policy (`www/policy/`), whose ReLU outputs are mostly zeros, unlike a
/// freshly initialised network's.
fn shipped() -> BatchNet {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../www/policy");
    let read = |name: &str| std::fs::read(dir.join(name)).expect("the shipped policy");
    let manifest = String::from_utf8(read("manifest.json")).expect("UTF-8");
    let weights = read("policy.safetensors");
    Weights::from_bytes(&manifest, &weights, &Device::Cpu)
        .expect("the shipped policy loads")
        .batch
}

fn bench_forward(c: &mut Criterion) {
    let dev = Device::Cpu;
    let mut group = c.benchmark_group("forward");
    let nets = [Preset::Cpu, Preset::Vector].map(|preset| {
        let cfg = preset.net();
        let (_, map) = QNetwork::init(&cfg, 1, &dev).expect("init");
        let net =
            BatchNet::new(&cfg, VarBuilder::from_varmap(&map, DType::F32, &dev)).expect("net");
        (preset.name(), net)
    });
    for (name, mut net) in [("shipped", shipped())].into_iter().chain(nets) {
        let obs = observations(32, net.uses_camera());
        for size in [1usize, 32] {
            let batch: Vec<&Obs> = obs[..size].iter().collect();
            group.throughput(Throughput::Elements(size as u64));
            group.bench_function(format!("{name}_x{size}"), |b| {
                b.iter(|| net.q_values(&batch).expect("forward"))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_forward);
criterion_main!(benches);
