//! The network against eq. 7–9 by hand and against an independent
//! direct-form implementation, one neuron and a whole network.

mod common;
use common::*;
use dynnet::{Activation, HostNetwork, LayerShape};

type Net64 = HostNetwork<f64>;

fn one_neuron(order: u8, sections: &[[f64; 5]]) -> (Net64, [f64; 2], f64, f64) {
    // 2 inputs, identity normalisation, tanh, slope 0.7, bias 0.3.
    let shape = [LayerShape {
        width: 1,
        order,
        activation: Activation::Tanh,
    }];
    let w = [0.8, -0.4];
    let (c, gs) = (0.3, 0.7);
    let mut p = vec![0.0, 0.0, 1.0, 1.0, 0.0, 1.0, w[0], w[1], c, gs];
    for s in sections {
        p.extend_from_slice(s);
    }
    (Net64::from_flat(2, &shape, &p).unwrap(), w, c, gs)
}

#[test]
fn order_one_neuron_by_hand() {
    // γ(k) = −a1 γ(k−1) + b0 φ(k) + b1 φ(k−1), a1 = −0.6, b0 = 0.5, b1 = 0.2.
    let (mut net, _, _, _) = one_neuron(1, &[[0.5, 0.2, 0.0, -0.6, 0.0]]);
    let xs = [[1.0, 0.0], [1.0, 2.0], [-1.0, 0.5]];
    // φ = 0.8 x1 − 0.4 x2 + 0.3 → 1.1, 0.3, −0.7
    // γ1 = 0.5·1.1 = 0.55
    // γ2 = 0.6·0.55 + 0.5·0.3 + 0.2·1.1 = 0.33 + 0.15 + 0.22 = 0.70
    // γ3 = 0.6·0.70 + 0.5·(−0.7) + 0.2·0.3 = 0.42 − 0.35 + 0.06 = 0.13
    let want = [0.55f64, 0.70, 0.13].map(|g| (0.7 * g).tanh());
    for (x, w) in xs.iter().zip(want) {
        let mut y = [0.0];
        net.step(x, &mut y).unwrap();
        assert!((y[0] - w).abs() < 1e-15, "{} vs {w}", y[0]);
    }
}

/// Eq. 8 in direct form with explicit histories.
struct Direct {
    a: Vec<f64>,
    b: Vec<f64>,
    phi: Vec<f64>,
    gam: Vec<f64>,
}
impl Direct {
    fn new(a: Vec<f64>, b: Vec<f64>) -> Self {
        let n = a.len();
        Direct {
            a,
            b,
            phi: vec![0.0; n],
            gam: vec![0.0; n],
        }
    }
    fn step(&mut self, phi: f64) -> f64 {
        self.phi.rotate_right(1);
        self.phi[0] = phi;
        let mut g = 0.0;
        for m in 0..self.b.len() {
            g += self.b[m] * self.phi[m];
        }
        for m in 1..self.a.len() {
            g -= self.a[m] * self.gam[m - 1];
        }
        self.gam.rotate_right(1);
        self.gam[0] = g;
        g
    }
}

fn polymul(p: &[f64], q: &[f64]) -> Vec<f64> {
    let mut r = vec![0.0; p.len() + q.len() - 1];
    for i in 0..p.len() {
        for j in 0..q.len() {
            r[i + j] += p[i] * q[j];
        }
    }
    r
}

/// eq. 8 coefficients of a cascade, multiplied out here (not by dynnet).
fn cascade(order: usize, sections: &[[f64; 5]]) -> (Vec<f64>, Vec<f64>) {
    let mut a = vec![1.0];
    let mut b = vec![1.0];
    for s in sections {
        a = polymul(&a, &[1.0, s[3], s[4]]);
        b = polymul(&b, &[s[0], s[1], s[2]]);
    }
    a.truncate(order + 1);
    b.truncate(order + 1);
    (a, b)
}

#[test]
fn orders_two_and_three_match_eq_8() {
    let cases: [(u8, Vec<[f64; 5]>); 2] = [
        (2, vec![[0.4, 0.1, -0.2, -1.1, 0.45]]),
        (
            3,
            vec![[0.4, 0.1, -0.2, -1.1, 0.45], [1.0, 0.3, 0.0, -0.5, 0.0]],
        ),
    ];
    for (order, secs) in cases {
        let (mut net, w, c, gs) = one_neuron(order, &secs);
        let (a, b) = cascade(order as usize, &secs);
        assert_eq!(a.len(), order as usize + 1);
        let mut da = [0.0; 5];
        let mut db = [0.0; 5];
        assert_eq!(
            net.direct_form(0, 0, &mut da, &mut db),
            Some(order as usize)
        );
        for i in 0..=order as usize {
            assert!((da[i] - a[i]).abs() < 1e-15 && (db[i] - b[i]).abs() < 1e-15);
        }
        let mut d = Direct::new(a, b);
        let mut rng = Lcg(order as u64);
        for _ in 0..200 {
            let x = [rng.sym(), rng.sym()];
            let phi = w[0] * x[0] + w[1] * x[1] + c;
            let want = (gs * d.step(phi)).tanh();
            let mut y = [0.0];
            net.step(&x, &mut y).unwrap();
            assert!(
                (y[0] - want).abs() < 1e-12,
                "order {order}: {} vs {want}",
                y[0]
            );
        }
    }
}

/// A whole network in direct form, written independently of dynnet.
struct DirectNet {
    shapes: Vec<LayerShape>,
    n_inputs: usize,
    p: Vec<f64>,
    filters: Vec<Vec<Direct>>,
}

impl DirectNet {
    fn new(n_inputs: usize, shapes: &[LayerShape], p: &[f64]) -> Self {
        let n_out = shapes.last().unwrap().width as usize;
        let mut k = 2 * n_inputs + 2 * n_out;
        let mut filters = Vec::new();
        let mut m = n_inputs;
        for s in shapes {
            let n = s.width as usize;
            k += n * m + 2 * n;
            let mut layer = Vec::new();
            for _ in 0..n {
                let secs: Vec<[f64; 5]> = (0..s.sections())
                    .map(|q| {
                        let c = &p[k + 5 * q..k + 5 * q + 5];
                        [c[0], c[1], c[2], c[3], c[4]]
                    })
                    .collect();
                k += 5 * s.sections();
                let (a, b) = cascade(s.order as usize, &secs);
                layer.push(Direct::new(a, b));
            }
            filters.push(layer);
            m = n;
        }
        DirectNet {
            shapes: shapes.to_vec(),
            n_inputs,
            p: p.to_vec(),
            filters,
        }
    }

    fn step(&mut self, x: &[f64]) -> Vec<f64> {
        let ni = self.n_inputs;
        let n_out = self.shapes.last().unwrap().width as usize;
        let p = &self.p;
        let mut a: Vec<f64> = (0..ni).map(|i| (x[i] - p[i]) / p[ni + i]).collect();
        let mut k = 2 * ni + 2 * n_out;
        for (l, s) in self.shapes.iter().enumerate() {
            let n = s.width as usize;
            let m = a.len();
            let w = &p[k..k + n * m];
            let bias = &p[k + n * m..k + n * m + n];
            let slope = &p[k + n * m + n..k + n * m + 2 * n];
            k += n * m + 2 * n + 5 * n * s.sections();
            a = (0..n)
                .map(|j| {
                    let phi: f64 = (0..m).map(|i| w[j * m + i] * a[i]).sum::<f64>() + bias[j];
                    let g = self.filters[l][j].step(phi);
                    match s.activation {
                        Activation::Tanh => (slope[j] * g).tanh(),
                        Activation::Linear => slope[j] * g,
                        Activation::Logistic => 1.0 / (1.0 + (-slope[j] * g).exp()),
                        Activation::FastTanh => unreachable!(),
                    }
                })
                .collect();
        }
        let om = &p[2 * ni..2 * ni + n_out];
        let os = &p[2 * ni + n_out..2 * ni + 2 * n_out];
        (0..n_out).map(|i| a[i] * os[i] + om[i]).collect()
    }
}

#[test]
fn network_step_response_matches_direct_form() {
    let shapes = [
        LayerShape {
            width: 5,
            order: 2,
            activation: Activation::Tanh,
        },
        LayerShape {
            width: 4,
            order: 1,
            activation: Activation::Logistic,
        },
        LayerShape {
            width: 2,
            order: 3,
            activation: Activation::Linear,
        },
    ];
    let mut rng = Lcg(42);
    let p = random_params(&mut rng, 3, &shapes, 2.0, true);
    let mut net = Net64::from_flat(3, &shapes, &p).unwrap();
    let mut direct = DirectNet::new(3, &shapes, &p);
    let x = [20.0, -5.0, 60.0];
    let mut worst: f64 = 0.0;
    let mut moved: f64 = 0.0;
    let mut first = None;
    for _ in 0..500 {
        let mut y = [0.0; 2];
        net.step(&x, &mut y).unwrap();
        let want = direct.step(&x);
        first.get_or_insert(y);
        for i in 0..2 {
            worst = worst.max((y[i] - want[i]).abs());
            moved = moved.max((y[i] - first.unwrap()[i]).abs());
        }
    }
    assert!(worst < 1e-10, "max difference {worst}");
    assert!(moved > 1e-3, "the step response should move");
}
