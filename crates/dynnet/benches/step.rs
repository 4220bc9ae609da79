//! Host-side cost of one reference-network step (3 → 16 tanh → 6 linear,
//! order 2) in f32 and f64, of each activation, and of one step of the
//! trained zak110 state-space model (8 states, 3 inputs, 32 tanh) in f32
//! and f64 — the paper's demo network (3 → 16 fast tanh → 6) beside it.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use dynnet::{load, Activation, LayerShape, RefNetwork};

fn nets() -> (RefNetwork<f32>, RefNetwork<f64>) {
    let bytes = include_bytes!("../tests/fixtures/reference.rvnt");
    let m = load::<2, 16, 160, 1>(bytes).unwrap();
    let n32 = m.network;
    let mut flat = vec![0.0f32; n32.param_count()];
    n32.to_flat(&mut flat).unwrap();
    let f64s: Vec<f64> = flat.iter().map(|v| *v as f64).collect();
    let shapes: Vec<LayerShape> = n32.shapes().to_vec();
    let n64 = RefNetwork::<f64>::from_flat(3, &shapes, &f64s).unwrap();
    (n32, n64)
}

fn bench(c: &mut Criterion) {
    let (mut n32, mut n64) = nets();
    let mut y32 = [0.0f32; 6];
    let mut y64 = [0.0f64; 6];
    let mut k = 0u32;
    c.bench_function("reference net step f32", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let x = [(k % 200) as f32 * 2.0, 50.0, -20.0];
            n32.step(black_box(&x), &mut y32).unwrap();
            black_box(y32[0])
        })
    });
    c.bench_function("reference net step f64", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let x = [(k % 200) as f64 * 2.0, 50.0, -20.0];
            n64.step(black_box(&x), &mut y64).unwrap();
            black_box(y64[0])
        })
    });
    // The same network with the fast tanh in the hidden layer.
    let mut flat = vec![0.0f32; n32.param_count()];
    n32.to_flat(&mut flat).unwrap();
    let mut shapes = n32.shapes().to_vec();
    shapes[0].activation = Activation::FastTanh;
    let mut nf = RefNetwork::<f32>::from_flat(3, &shapes, &flat).unwrap();
    c.bench_function("reference net step f32 fast tanh", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let x = [(k % 200) as f32 * 2.0, 50.0, -20.0];
            nf.step(black_box(&x), &mut y32).unwrap();
            black_box(y32[0])
        })
    });
    // The two trained zak110 models that the firmware flies.
    let ss_bytes = include_bytes!("../../../firmware-sim/models/zak110_ss.rvnt");
    let mut ss32 = dynnet::load_state_space::<9, 4, 32, 32>(ss_bytes)
        .unwrap()
        .model;
    let mut flat = vec![0.0f32; ss32.param_count()];
    ss32.to_flat(&mut flat).unwrap();
    let f64s: Vec<f64> = flat.iter().map(|v| *v as f64).collect();
    let mut ss64 =
        dynnet::StateSpace::<f64, 9, 4, 32, 32>::from_flat(ss32.shape(), 0.1, &f64s).unwrap();
    c.bench_function("zak110 state-space step f32", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let x = [(k % 200) as f32 * 2.0, 50.0, -20.0];
            ss32.step(black_box(&x), &mut y32).unwrap();
            black_box(y32[0])
        })
    });
    c.bench_function("zak110 state-space step f64", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let x = [(k % 200) as f64 * 2.0, 50.0, -20.0];
            ss64.step(black_box(&x), &mut y64).unwrap();
            black_box(y64[0])
        })
    });
    let demo = include_bytes!("../../../firmware-sim/models/zak110.rvnt");
    let mut dn = load::<2, 16, 160, 1>(demo).unwrap().network;
    c.bench_function("zak110 demo network step f32", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let x = [(k % 200) as f32 * 2.0, 50.0, -20.0];
            dn.step(black_box(&x), &mut y32).unwrap();
            black_box(y32[0])
        })
    });
    let xs: Vec<f32> = (0..256).map(|i| (i as f32 - 128.0) / 25.0).collect();
    for a in [Activation::Tanh, Activation::FastTanh, Activation::Logistic] {
        c.bench_function(&format!("activation {a:?} f32 x256"), |b| {
            b.iter(|| {
                let mut s = 0.0f32;
                for &x in black_box(&xs) {
                    s += a.apply(x);
                }
                s
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
