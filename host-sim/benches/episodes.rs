//! Control steps per second of evaluation batches (`host_sim::batch::run_batch`): the
//! nominal victim (a full 34 -> 128 -> 128 -> 12 forward pass every control step, its
//! weights all zero), firmware controller, 4 physics steps and the fall check per control
//! step, on 1 and on 2 rayon threads. Throughput is in control steps (10 ms of robot time).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};

use host_sim::batch::{run_batch, EvalSetup};
use host_sim::robots::load_named;
use host_sim::victim::nominal_victim;

/// Episodes per batch and control steps per episode.
const EPISODES: u32 = 4;
const STEPS: u32 = 100;

fn batches(c: &mut Criterion) {
    let mut group = c.benchmark_group("control_batch");
    group.sample_size(10);
    group.throughput(Throughput::Elements(u64::from(EPISODES * STEPS)));
    for robot in ["anymal", "aliengo"] {
        let config = load_named(robot).unwrap_or_else(|e| panic!("{e}"));
        let victim = nominal_victim(&config);
        let setup = EvalSetup::clean(&config, host_sim::victim::PolicyRef::Fixed(victim.get()), 1, STEPS);
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap_or_else(|e| panic!("{e}"));
            group.bench_function(format!("{robot}/{threads}_threads"), |b| {
                b.iter(|| pool.install(|| run_batch(&setup, EPISODES, &|| {})).map(|r| r.len()))
            });
        }
    }
    group.finish();
}

criterion_group!(benches, batches);
criterion_main!(benches);
