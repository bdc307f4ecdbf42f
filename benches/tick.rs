//! Criterion benchmark of the controller tick (developers; `capwalk bench` is the user's figure).

use criterion::{Criterion, criterion_group, criterion_main};

use capwalk::config::Config;
use capwalk::controller::{Controller, RunChoices, WalkRequest};
use capwalk::walking::feasibility::ZmpRegion;
use capwalk::walking::walker::PhaseKind;

fn tick(c: &mut Criterion) {
    let config = Config::default_config().expect("shipped config");
    let mut command = config.initial_command();
    command.placement.forward = [0.04, 0.04];
    let walk = WalkRequest {
        walk: true,
        command,
    };
    let mut controller =
        Controller::new(&config, &RunChoices::from_config(&config)).expect("controller");
    for _ in 0..600 {
        let m = controller.ideal_measurement();
        controller.tick(&walk, &m);
    }
    c.bench_function("tick_steady_walk", |b| {
        b.iter(|| {
            let m = controller.ideal_measurement();
            controller.tick(&walk, &m).joints
        })
    });

    // Algorithm 1 at full N: an infeasible command in the middle of a single support.
    let setup = RunChoices {
        region: ZmpRegion::REDUCED,
        ..RunChoices::from_config(&config)
    };
    let mut base = Controller::new(&config, &setup).expect("controller");
    let gentle = WalkRequest {
        walk: true,
        command: config.initial_command(),
    };
    while !(base.output().phase == PhaseKind::SingleSupport && base.output().step >= 2) {
        let m = base.ideal_measurement();
        base.tick(&gentle, &m);
    }
    let mut bad = command;
    bad.placement.forward = [config.limits.max_forward; 2];
    let push = WalkRequest {
        walk: true,
        command: bad,
    };
    c.bench_function("tick_algorithm_1_full_n", |b| {
        b.iter_batched(
            || base.clone(),
            |mut ctrl| {
                let m = ctrl.ideal_measurement();
                ctrl.tick(&push, &m).joints
            },
            criterion::BatchSize::SmallInput,
        )
    });
}

criterion_group!(benches, tick);
criterion_main!(benches);
