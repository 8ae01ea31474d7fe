//! The inference forward pass ([`BatchNet`]): one observation (`simulate`, the page) and a
//! lockstep batch of 32 (`ecodrive eval`), for the shipped policy's shape (`cpu`) and the
//! `vector` preset. `cargo bench -p ecodrive-core --features nn --bench network`.

use candle_core::{DType, Device};
use candle_nn::VarBuilder;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use ecodrive_core::agent::Obs;
use ecodrive_core::agent::obs::IMAGE_LEN;
use ecodrive_core::ego::sensors::OBS_LEN;
use ecodrive_core::network::{BatchNet, Preset, QNetwork};

fn observations(n: usize, camera: bool) -> Vec<Obs> {
    (0..n)
        .map(|i| Obs {
            vectors: std::array::from_fn(|k| {
                std::array::from_fn(|j| ((i * 31 + k * OBS_LEN + j) as f32 * 0.37).fract())
            }),
            image: camera.then(|| (0..IMAGE_LEN).map(|p| ((p * 7 + i) % 251) as u8).collect()),
        })
        .collect()
}

fn bench_forward(c: &mut Criterion) {
    let dev = Device::Cpu;
    let mut group = c.benchmark_group("forward");
    for preset in [Preset::Cpu, Preset::Vector] {
        let cfg = preset.net();
        let (_, map) = QNetwork::init(&cfg, 1, &dev).expect("init");
        let mut net =
            BatchNet::new(&cfg, VarBuilder::from_varmap(&map, DType::F32, &dev)).expect("net");
        let obs = observations(32, cfg.conv.is_some());
        for size in [1usize, 32] {
            let batch: Vec<&Obs> = obs[..size].iter().collect();
            group.throughput(Throughput::Elements(size as u64));
            group.bench_function(format!("{}_x{size}", preset.name()), |b| {
                b.iter(|| net.q_values(&batch).expect("forward"))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_forward);
criterion_main!(benches);
