//! Camera frames per second, single thread: the 320x160 render of a scene with 100
//! vehicles (a dense queue filling all five lanes ahead of the ego, the signal in view) and
//! of a real world after warm-up at the spec's demand; then the resize to 80x80 and the
//! select-stack push that follow each kept frame. Throughput is in frames.
//!
//! Times are the bench thread's CPU time (CLOCK_THREAD_CPUTIME_ID where there is one), so
//! other processes sharing the cores do not inflate them; elsewhere, wall-clock time.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use ecodrive_core::agent::obs::ImageStack;
use ecodrive_core::camera::preprocess::{INPUT_PLANE, resize};
use ecodrive_core::camera::{Renderer, Scene};
use ecodrive_core::config::RoadConfig;
use ecodrive_core::world::{EgoCommand, Phase, VehicleType, World};
use ecodrive_core::{Scenario, WorldConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// 100 vehicles, 20 per lane at 7 m spacing from 10 m ahead of the ego to past the line.
fn dense() -> Scene {
    let mut s = Scene::new(&RoadConfig::default(), 380.0, 2, Phase::Red);
    for lane in 0..5 {
        for k in 0..20 {
            let t = VehicleType::ALL[(lane + k) % 5];
            s.add(t, lane, 394.5 + 7.0 * k as f64, k % 2 == 0);
        }
    }
    s
}

/// The ego's view 30 s after its entry in C30S20, seed 1 (the ego held at its entry speed).
fn from_world() -> Scene {
    let cfg = WorldConfig::default();
    let entry = "C30S20".parse::<Scenario>().map(|s| s.entry()).ok();
    let mut w = World::new(&cfg, entry, &mut ChaCha8Rng::seed_from_u64(1)).expect("world");
    while w.ego_run().is_none_or(|r| r.steps < 1500) {
        w.step(&EgoCommand::default());
    }
    Scene::from_world(&w).expect("the ego is on the road")
}

#[cfg(target_os = "linux")]
fn now() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid pointer.
    let ok = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) } == 0;
    if ok {
        Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
    } else {
        wall()
    }
}

#[cfg(not(target_os = "linux"))]
fn now() -> Duration {
    wall()
}

fn wall() -> Duration {
    use std::sync::OnceLock;
    static START: OnceLock<Instant> = OnceLock::new();
    START.get_or_init(Instant::now).elapsed()
}

/// Runs `f` `n` times and returns the CPU time it took.
fn timed(n: u64, mut f: impl FnMut()) -> Duration {
    let start = now();
    for _ in 0..n {
        f();
    }
    now() - start
}

fn bench_camera(c: &mut Criterion) {
    let mut group = c.benchmark_group("camera");
    group.throughput(Throughput::Elements(1));
    let mut r = Renderer::new();
    let scenes = [
        ("render_dense_100veh", dense()),
        ("render_world", from_world()),
        ("render_empty_road", {
            let mut s = dense();
            s.vehicles.clear();
            s
        }),
    ];
    for (name, scene) in scenes {
        eprintln!("{name}: {} vehicles in the scene", scene.vehicles.len());
        group.bench_function(name, |b| {
            b.iter_custom(|n| {
                timed(n, || {
                    black_box(r.render(black_box(&scene))[0]);
                })
            })
        });
    }
    let frame = *r.render(&dense());
    let mut input = [0u8; 3 * INPUT_PLANE];
    let mut stack = ImageStack::default();
    stack.reset(&input);
    group.bench_function("resize_and_stack", |b| {
        b.iter_custom(|n| {
            timed(n, || {
                resize(black_box(&frame), &mut input);
                stack.push(&input);
                black_box(stack.tensor()[0]);
            })
        })
    });
    group.finish();
}

criterion_group!(benches, bench_camera);
criterion_main!(benches);
