//! Host time of one `onboard::Controller::tick()` with the trained model.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use onboard::{Ahrs, Config, Controller, Sensors, Sticks};

fn bench(c: &mut Criterion) {
    let model = include_bytes!("../models/zak110.rvnt");
    let mut storage = Box::new(onboard::ModelStorage::placeholder());
    let mut ctl = Controller::new(Config::ZAK110, &mut storage, model);
    assert!(ctl.has_model());
    let mut k = 0u32;
    c.bench_function("onboard tick (zak110 model)", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let s = Sticks {
                surge: ((k % 50) as f32) / 50.0,
                heave: 0.2,
                yaw: -0.1,
            };
            let sensors = Sensors {
                dvl: if k.is_multiple_of(2) {
                    Some([0.5, 0.0, 0.1])
                } else {
                    None
                },
                ahrs: Some(Ahrs {
                    attitude: [0.01, 0.02, 1.0],
                    rates: [0.0, 0.0, 0.1],
                }),
                depth: Some(10.0),
            };
            black_box(ctl.tick(black_box(&s), &sensors))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
