//! Physics steps per second of the whole world, single thread: at the spec's default demand
//! after warm-up, and with the demand raised until about 100 vehicles are on the road.
//! Throughput is reported in vehicle-updates (vehicles on the road x steps).

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use ecodrive_core::WorldConfig;
use ecodrive_core::world::{EgoCommand, World};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

const STEPS: u64 = 500;

/// A world at `demand` veh/h/lane after 300 s of traffic, and its mean vehicle count.
fn warmed(demand: f64) -> (World, f64) {
    let mut cfg = WorldConfig::default();
    cfg.traffic.demand = vec![demand; 5];
    let mut w = World::new(&cfg, None, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    for _ in 0..15_000 {
        w.step(&EgoCommand::default());
    }
    let mut probe = w.clone();
    let mut total = 0usize;
    for _ in 0..STEPS {
        probe.step(&EgoCommand::default());
        total += probe.vehicles().len();
    }
    (w, total as f64 / STEPS as f64)
}

fn bench_world(c: &mut Criterion) {
    let mut group = c.benchmark_group("world_step");
    // 360 veh/h/lane is the spec's default; 700 fills the road to about 100 vehicles.
    for demand in [360.0, 700.0] {
        let (world, vehicles) = warmed(demand);
        eprintln!("demand {demand} veh/h/lane: {vehicles:.1} vehicles on the road");
        group.throughput(Throughput::Elements((vehicles * STEPS as f64) as u64));
        group.bench_function(format!("{demand}vph_{vehicles:.0}veh_x{STEPS}"), |b| {
            b.iter_batched_ref(
                || world.clone(),
                |w| {
                    for _ in 0..STEPS {
                        w.step(&EgoCommand::default());
                    }
                },
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, bench_world);
criterion_main!(benches);
