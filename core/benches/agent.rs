//! The training environment's speed, single thread, vector-only observation: decisions per
//! second (one decision = 4 physics steps with the rules at each) at the spec's default
//! traffic, and the cost of a reset (warm-up of 120 s of traffic plus the entry).

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use ecodrive_core::Scenario;
use ecodrive_core::agent::{ActionSource, Env, EnvConfig, RandomActions};

const DECISIONS: u64 = 200;

fn bench_env(c: &mut Criterion) {
    let scenario: Scenario = "C30S20".parse().expect("a grid scenario");
    let mut env = Env::new(EnvConfig::default()).expect("the default configuration");
    let first = env.reset(1, Some(scenario)).expect("reset");

    let mut group = c.benchmark_group("env");
    group.throughput(Throughput::Elements(DECISIONS));
    group.bench_function(format!("step_x{DECISIONS}"), |b| {
        b.iter_batched_ref(
            || (env.clone(), RandomActions::new(7), first.clone()),
            |(env, source, obs)| {
                for _ in 0..DECISIONS {
                    let step = env
                        .step(source.pick(obs).expect("action").index())
                        .expect("step");
                    *obs = step.obs;
                    if step.terminated || step.truncated {
                        break;
                    }
                }
            },
            BatchSize::LargeInput,
        )
    });
    group.throughput(Throughput::Elements(1));
    group.bench_function("reset", |b| {
        b.iter(|| env.reset(1, Some(scenario)).expect("reset"))
    });
    group.finish();
}

criterion_group!(benches, bench_env);
criterion_main!(benches);
