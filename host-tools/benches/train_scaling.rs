//! Cost + gradient of both model kinds against the length of the training
//! data (0.5 h, 2 h, 8 h at 10 Hz; `ROVNET_BENCH_32H=1` adds 32 h), to
//! see whether the time per iteration grows linearly with the data.
//! The data are synthetic: piecewise-constant thrust steps and a stable
//! linear response (the cost's arithmetic does not depend on the values).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use host_tools::identify::network::{Arch, Norm, Problem, Sequence};
use host_tools::identify::state_space::{Spec, StateProblem, StateSequence, Window};

/// `n` samples of 3 inputs and 6 outputs.
fn data(n: usize) -> Sequence {
    let mut s: u64 = 0x9e3779b97f4a7c15;
    let mut rnd = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut u = [0.0; 3];
    let mut y = [0.0; 6];
    let (mut x, mut ys) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for k in 0..n {
        if k % 50 == 0 {
            u = [400.0 * rnd(), 300.0 * rnd(), 100.0 * rnd()];
        }
        for i in 0..6 {
            y[i] = 0.95 * y[i] + 0.0005 * u[i % 3];
        }
        x.push(u.to_vec());
        ys.push(y.to_vec());
    }
    Sequence {
        name: format!("{n}"),
        x,
        y: ys,
    }
}

fn bench(c: &mut Criterion) {
    let mut hours = vec![0.5, 2.0, 8.0];
    if std::env::var_os("ROVNET_BENCH_32H").is_some() {
        hours.push(32.0);
    }
    let mut g = c.benchmark_group("train_scaling");
    g.sample_size(10);
    for &h in &hours {
        let n = (h * 36_000.0) as usize;
        let seq = data(n);
        let arch = Arch {
            n_inputs: 3,
            shapes: vec![
                dynnet::LayerShape {
                    width: 16,
                    order: 2,
                    activation: dynnet::Activation::FastTanh,
                },
                dynnet::LayerShape {
                    width: 6,
                    order: 2,
                    activation: dynnet::Activation::Linear,
                },
            ],
            bias: true,
        };
        let seqs = vec![seq];
        let pr = Problem {
            arch,
            norm: Norm::from_data(&seqs),
            seqs: seqs.clone(),
            burn_in: 0,
        };
        let theta = pr.init(1);
        g.bench_with_input(
            BenchmarkId::new("network cost+gradient", format!("{h} h")),
            &h,
            |b, _| b.iter(|| pr.cost_grad(&theta)),
        );
        let ss: Vec<StateSequence> = seqs
            .iter()
            .map(|s| StateSequence {
                u: s.x.clone(),
                x: s.y.clone(),
            })
            .collect();
        let n = ss[0].x[0].len();
        let sp = StateProblem::new(ss, &Spec::plain(32, 6, n, Window::Seconds(6.0)), 0.1);
        let theta = sp.init(1);
        g.bench_with_input(
            BenchmarkId::new("state-space cost+gradient (6 s windows)", format!("{h} h")),
            &h,
            |b, _| b.iter(|| sp.cost_grad(&theta)),
        );
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
