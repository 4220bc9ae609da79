//! Cost of one gradient evaluation (BPTT) versus one forward pass on the
//! `rovnet demo --quick` training data (3 sequences, 3,603 samples), for
//! both model kinds: the paper's network (3 → 16 tanh → 6 linear, order
//! 2) and the demo's state-space model (8 states u…r φ θ, 3 inputs, 32
//! fast-tanh neurons, 6 s windows).

use criterion::{criterion_group, criterion_main, Criterion};
use host_tools::data::sequences::{load_sequences, CurrentMode};
use host_tools::identify::network::{Arch, Norm, Problem};
use host_tools::identify::state_space::{Spec, StateProblem, StateSequence, Window};

fn bench(c: &mut Criterion) {
    let dir = std::env::temp_dir().join("rovnet-bench-gradient");
    if !dir.join("data/train_prbs.csv").exists() {
        let st = std::process::Command::new(env!("CARGO_BIN_EXE_rovnet"))
            .args(["demo", "--quick", "--out"])
            .arg(&dir)
            .status()
            .unwrap();
        assert!(st.success());
    }
    let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    let files: Vec<_> = ["train_operator", "train_multisine", "train_prbs"]
        .iter()
        .map(|n| dir.join(format!("data/{n}.csv")))
        .collect();
    let (seqs, _) = load_sequences(
        &files,
        &names(&["tau_x", "tau_z", "tau_n"]),
        &names(&["u", "v", "w", "p", "q", "r"]),
        CurrentMode::Relative,
        None,
    )
    .unwrap();
    let arch = Arch {
        n_inputs: 3,
        shapes: vec![
            dynnet::LayerShape {
                width: 16,
                order: 2,
                activation: dynnet::Activation::Tanh,
            },
            dynnet::LayerShape {
                width: 6,
                order: 2,
                activation: dynnet::Activation::Linear,
            },
        ],
        bias: true,
    };
    let (ss_seqs, _) = load_sequences(
        &files,
        &names(&["tau_x", "tau_z", "tau_n"]),
        &names(&["u", "v", "w", "p", "q", "r", "phi", "theta"]),
        CurrentMode::Relative,
        None,
    )
    .unwrap();
    let ss: Vec<StateSequence> = ss_seqs
        .into_iter()
        .map(|s| StateSequence { u: s.x, x: s.y })
        .collect();
    let spec = Spec {
        activation: dynnet::Activation::FastTanh,
        ..Spec::plain(32, 6, 8, Window::Seconds(6.0))
    };
    let sp = StateProblem::new(ss, &spec, 0.1);
    let ss_theta = sp.init(1);
    let norm = Norm::from_data(&seqs);
    let pr = Problem {
        arch,
        norm,
        seqs,
        burn_in: 0,
    };
    let theta = pr.init(1);
    let mut g = c.benchmark_group("training");
    g.sample_size(20);
    g.bench_function("forward cost", |b| b.iter(|| pr.cost(&theta)));
    g.bench_function("cost + gradient", |b| b.iter(|| pr.cost_grad(&theta)));
    g.bench_function("state-space forward cost", |b| {
        b.iter(|| sp.cost(&ss_theta))
    });
    g.bench_function("state-space cost + gradient", |b| {
        b.iter(|| sp.cost_grad(&ss_theta))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
