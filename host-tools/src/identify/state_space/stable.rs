//! The state-space model's parametrisation: every parameter vector θ is a
//! model whose state stays bounded under any bounded input — it cannot
//! run away — with no constraint in training. The linear part contracts
//! (its matrix `A` is Schur-stable for every θ, through a Lyapunov
//! certificate built into the parametrisation, as in the direct
//! parametrisation of Revay, Wang & Manchester's recurrent equilibrium
//! networks, IEEE TAC 2023); the hidden layer's contribution is bounded
//! (tanh), so it moves the state by at most a bounded amount.
//!
//! # The model, in normalised coordinates
//!
//! The stable states `x_c` (`n`), the integrating states `x_p` (`p`: a
//! position that integrates a velocity, never fed back), the inputs `u`
//! (`m`, clamped) and `q` hidden neurons:
//!
//! ```text
//! z     = tanh(W₁·x_c + U·u + b₁)
//! x_c⁺  = A·x_c + B_z·z + B_u·u + b
//! x_p⁺  = x_p + C_p·x_c + D_p·u + e_p
//! ```
//!
//! so `‖x_c‖` in the metric `M` of `A` obeys `‖x_c⁺‖ ≤ ρ·‖x_c‖ + c` with
//! `ρ < 1` and `c` the largest `‖B_z·z + B_u·u + b‖` (finite: `|z| ≤ 1`, `u`
//! clamped): the state returns to within `c/(1 − ρ)` from anywhere. The
//! integrating states add a linear read-out of the stable ones and do not
//! feed back, so they stay bounded whenever the read-out averages to zero
//! and otherwise grow as the position of a bounded velocity does.
//!
//! # Why `A` is stable
//!
//! From free matrices `X` (2n×2n) and `Y` (n×n), with `r = √δ` (δ each
//! stable state's typical increment per step, fixed by the data) and
//! `D = diag(r)`:
//!
//! ```text
//! K = XᵀX + εI = [[K₁₁, K₂₁ᵀ], [K₂₁, K₂₂]]
//! M₁₁ = D·K₁₁·D,  M₂₁ = K₂₁·D,  M₂₂ = K₂₂
//! P = M₂₂,  F = M₂₁ + M₂₂,  E = ½(M₁₁ + M₂₁ + M₂₁ᵀ + 2M₂₂ + D(Y − Yᵀ)D)
//! A = E⁻¹F
//! ```
//!
//! The congruence `[x; x⁺] → [x; x⁺ − x]` and the scaling by `D` take
//! `K ≻ 0` to `[[E + Eᵀ − P, Fᵀ], [F, P]] ≻ 0`, whose Schur complement
//! with `E + Eᵀ − P ⪯ EᵀP⁻¹E` gives `AᵀEᵀP⁻¹EA ≺ EᵀP⁻¹E`: `A` contracts in
//! the metric `EᵀP⁻¹E` (`E` is invertible because `E + Eᵀ ≻ P ≻ 0`).
//! Every stable `A` has such a θ (its Lyapunov matrix gives one,
//! [`Dims::start`]). The congruence and the scaling change no model, only
//! how θ reaches it: a model sampled fast next to its time constants has
//! `A ≈ I`, where the plain certificate's matrix is nearly singular and its
//! square root ill-conditioned; here `θ = 0` in the blocks that make
//! `A − I` is `A = I`, and a unit of θ moves `A` by about one increment.
//!
//! The other weights are θ's entries as the runtime uses them: `B_z`,
//! `B_u` and `b` in units of each state's typical increment (`δ`).

use nalgebra::{DMatrix, DVector};

/// The margin `ε` of `K = XᵀX + εI`.
pub const EPS: f64 = 1e-4;

/// The sizes of the parametrisation and the stable states' scales.
#[derive(Clone, Debug, PartialEq)]
pub struct Dims {
    /// The number of stable states `x_c`, `n`.
    pub n: usize,
    /// The number of hidden tanh neurons `z`, `q`.
    pub q: usize,
    /// The number of inputs `u`, `m`.
    pub m: usize,
    /// The number of integrating states `x_p`, `p` (positions).
    pub p: usize,
    /// `δ` per stable state: its typical increment per step in
    /// normalised units.
    pub delta: Vec<f64>,
}

/// The explicit model of a θ in normalised coordinates, states in the
/// parametrisation's order (stable, then integrating).
#[derive(Clone, Debug, PartialEq)]
pub struct Explicit {
    /// `A` over all states (`n + p` square; the integrating rows are
    /// `[C_p, I]`, their columns zero elsewhere).
    pub a: DMatrix<f64>,
    /// `B_u` (`(n + p) × m`).
    pub bu: DMatrix<f64>,
    /// `B_z` (`(n + p) × q`; zero integrating rows).
    pub bz: DMatrix<f64>,
    /// `b` (`n + p`).
    pub b: DVector<f64>,
    /// `W₁` (`q × (n + p)`; zero integrating columns).
    pub w1: DMatrix<f64>,
    /// `U` (`q × m`).
    pub u1: DMatrix<f64>,
    /// `b₁` (`q`): the hidden neurons' biases.
    pub b1: DVector<f64>,
}

impl Explicit {
    /// All zeros, of the sizes of `d` (a gradient to add into).
    pub fn zeros(d: &Dims) -> Explicit {
        let nx = d.n + d.p;
        Explicit {
            a: DMatrix::zeros(nx, nx),
            bu: DMatrix::zeros(nx, d.m),
            bz: DMatrix::zeros(nx, d.q),
            b: DVector::zeros(nx),
            w1: DMatrix::zeros(d.q, nx),
            u1: DMatrix::zeros(d.q, d.m),
            b1: DVector::zeros(d.q),
        }
    }
}

/// What [`Dims::explicit`] computes on the way, for [`Dims::pullback`].
#[derive(Clone, Debug)]
pub struct Cache {
    x: DMatrix<f64>,
    e_inv: DMatrix<f64>,
    /// `A` of the stable states.
    a: DMatrix<f64>,
}

/// θ split into its blocks (views of the parameter vector).
struct Blocks<'a> {
    x: &'a [f64],
    y: &'a [f64],
    w1: &'a [f64],
    u1: &'a [f64],
    b1: &'a [f64],
    bz: &'a [f64],
    bu: &'a [f64],
    b: &'a [f64],
    cp: &'a [f64],
    dp: &'a [f64],
    ep: &'a [f64],
}

impl Dims {
    fn sizes(&self) -> (usize, usize, usize, usize) {
        (self.n, self.q, self.m, self.p)
    }

    /// The block lengths of θ, in order: `X Y W₁ U b₁ B_z B_u b C_p D_p
    /// e_p` (matrices row-major).
    pub fn lengths(&self) -> [usize; 11] {
        let (n, q, m, p) = self.sizes();
        [
            4 * n * n,
            n * n,
            q * n,
            q * m,
            q,
            n * q,
            n * m,
            n,
            p * n,
            p * m,
            p,
        ]
    }

    /// Length of θ.
    pub fn len(&self) -> usize {
        self.lengths().iter().sum()
    }

    /// Whether θ is empty (never: a model has a state).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn split<'a>(&self, theta: &'a [f64]) -> Blocks<'a> {
        let mut rest = theta;
        let mut take = |k: usize| {
            let (a, b) = rest.split_at(k);
            rest = b;
            a
        };
        let l = self.lengths();
        Blocks {
            x: take(l[0]),
            y: take(l[1]),
            w1: take(l[2]),
            u1: take(l[3]),
            b1: take(l[4]),
            bz: take(l[5]),
            bu: take(l[6]),
            b: take(l[7]),
            cp: take(l[8]),
            dp: take(l[9]),
            ep: take(l[10]),
        }
    }

    fn d_r(&self) -> DMatrix<f64> {
        DMatrix::from_diagonal(&DVector::from_iterator(
            self.n,
            self.delta.iter().map(|d| d.sqrt()),
        ))
    }

    /// The explicit model of θ (`None` where it has no finite one: a
    /// non-finite θ, or `E` singular in floating point).
    pub fn explicit(&self, theta: &[f64]) -> Option<(Explicit, Cache)> {
        let (n, q, m, p) = self.sizes();
        if theta.len() != self.len() || theta.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let t = self.split(theta);
        let x = DMatrix::from_row_slice(2 * n, 2 * n, t.x);
        let y = DMatrix::from_row_slice(n, n, t.y);
        let mut k = x.transpose() * &x;
        for i in 0..2 * n {
            k[(i, i)] += EPS;
        }
        let dr = self.d_r();
        let m11 = &dr * k.view((0, 0), (n, n)) * &dr;
        let m21 = k.view((n, 0), (n, n)) * &dr;
        let m22 = k.view((n, n), (n, n)).into_owned();
        let f = &m21 + &m22;
        let skew = &dr * (&y - y.transpose()) * &dr;
        let e = (&m11 + &m21 + m21.transpose() + &m22 * 2.0 + skew) * 0.5;
        let e_inv = e.try_inverse()?;
        let a = &e_inv * f;
        let delta = DVector::from_column_slice(&self.delta);
        let dd = DMatrix::from_diagonal(&delta);
        let mut ex = Explicit::zeros(self);
        ex.a.view_mut((0, 0), (n, n)).copy_from(&a);
        ex.bz
            .rows_mut(0, n)
            .copy_from(&(&dd * DMatrix::from_row_slice(n, q, t.bz)));
        ex.bu
            .rows_mut(0, n)
            .copy_from(&(&dd * DMatrix::from_row_slice(n, m, t.bu)));
        ex.b.rows_mut(0, n)
            .copy_from(&delta.component_mul(&DVector::from_column_slice(t.b)));
        if p > 0 {
            ex.a.view_mut((n, 0), (p, n))
                .copy_from(&DMatrix::from_row_slice(p, n, t.cp));
            for i in n..n + p {
                ex.a[(i, i)] = 1.0;
            }
            ex.bu
                .rows_mut(n, p)
                .copy_from(&DMatrix::from_row_slice(p, m, t.dp));
            ex.b.rows_mut(n, p)
                .copy_from(&DVector::from_column_slice(t.ep));
        }
        ex.w1
            .columns_mut(0, n)
            .copy_from(&DMatrix::from_row_slice(q, n, t.w1));
        ex.u1.copy_from(&DMatrix::from_row_slice(q, m, t.u1));
        ex.b1.copy_from(&DVector::from_column_slice(t.b1));
        Some((ex, Cache { x, e_inv, a }))
    }

    /// The gradient with respect to θ of a function whose gradient with
    /// respect to the explicit model is `gx` (at the θ `cache` is of):
    /// the chain rule back through [`Dims::explicit`].
    pub fn pullback(&self, cache: &Cache, gx: &Explicit) -> Vec<f64> {
        let (n, q, m, p) = self.sizes();
        let c = cache;
        let dr = self.d_r();
        // A = E⁻¹F: F̄ = E⁻ᵀĀ, Ē = −F̄·Aᵀ.
        let fbar = c.e_inv.transpose() * gx.a.view((0, 0), (n, n));
        let ebar = -(&fbar * c.a.transpose());
        // F = M₂₁ + M₂₂, E = ½(M₁₁ + M₂₁ + M₂₁ᵀ + 2M₂₂ + D(Y − Yᵀ)D).
        let m11bar = &ebar * 0.5;
        let m21bar = &fbar + (&ebar + ebar.transpose()) * 0.5;
        let m22bar = &fbar + &ebar;
        let sbar = &dr * (&ebar * 0.5) * &dr;
        let ybar = &sbar - sbar.transpose();
        // M₁₁ = D·K₁₁·D, M₂₁ = K₂₁·D, M₂₂ = K₂₂; K = XᵀX + εI.
        let mut kbar = DMatrix::zeros(2 * n, 2 * n);
        kbar.view_mut((0, 0), (n, n))
            .copy_from(&(&dr * m11bar * &dr));
        kbar.view_mut((n, 0), (n, n)).copy_from(&(m21bar * &dr));
        kbar.view_mut((n, n), (n, n)).copy_from(&m22bar);
        let xbar = &c.x * (&kbar + kbar.transpose());
        let mut out = Vec::with_capacity(self.len());
        rows(&xbar, &mut out);
        rows(&ybar, &mut out);
        rows(&gx.w1.columns(0, n).into_owned(), &mut out);
        rows(&gx.u1, &mut out);
        out.extend(gx.b1.iter());
        let delta = DVector::from_column_slice(&self.delta);
        let dd = DMatrix::from_diagonal(&delta);
        rows(&(&dd * gx.bz.rows(0, n)), &mut out);
        rows(&(&dd * gx.bu.rows(0, n)), &mut out);
        out.extend(delta.component_mul(&gx.b.rows(0, n).into_owned()).iter());
        if p > 0 {
            rows(&gx.a.view((n, 0), (p, n)).into_owned(), &mut out);
            rows(&gx.bu.rows(n, p).into_owned(), &mut out);
            out.extend(gx.b.rows(n, p).iter());
        }
        debug_assert_eq!(out.len(), self.len());
        let _ = (q, m);
        out
    }

    /// A θ for the linear model `a`, `bu`, `b` of the stable states (made
    /// stable by shrinking if it is not, in the metric `P` of
    /// `P − AᵀPA = 2·diag(δ)`, about `I` for a model whose states move at
    /// their typical rates), the integrating rows `integ`, and the hidden
    /// layer `w1` (q × n), `u1`, with the output `bz` (n × q, in the
    /// runtime's units: per typical increment).
    pub fn start(
        &self,
        a: &DMatrix<f64>,
        (bu, b): (&DMatrix<f64>, &DVector<f64>),
        (w1, u1, bz): (&DMatrix<f64>, &DMatrix<f64>, &DMatrix<f64>),
        integ: (&DMatrix<f64>, &DMatrix<f64>, &DVector<f64>),
    ) -> Vec<f64> {
        let n = self.n;
        let rho = spectral_radius(a);
        let a = if rho < 0.999 {
            a.clone()
        } else {
            a * (0.999 / rho)
        };
        let q2 = DMatrix::from_diagonal(&DVector::from_iterator(
            n,
            self.delta.iter().map(|d| 2.0 * d),
        ));
        // A stable `a` always has a Lyapunov matrix; rounding may still
        // leave `K − εI` indefinite, and a little more damping cures it.
        let mut a = a;
        let x = loop {
            if let Some(pm) = lyapunov(&a, &q2) {
                // E = P, F = P·A: M₂₂ = P, M₂₁ = P(A − I), M₁₁ = −(M₂₁ + M₂₁ᵀ).
                let m21 = &pm * &a - &pm;
                let m11 = -(&m21 + m21.transpose());
                let rinv = DMatrix::from_diagonal(&DVector::from_iterator(
                    n,
                    self.delta.iter().map(|d| 1.0 / d.sqrt()),
                ));
                let mut k = DMatrix::zeros(2 * n, 2 * n);
                k.view_mut((0, 0), (n, n))
                    .copy_from(&(&rinv * &m11 * &rinv));
                let k21 = &m21 * &rinv;
                k.view_mut((n, 0), (n, n)).copy_from(&k21);
                k.view_mut((0, n), (n, n)).copy_from(&k21.transpose());
                k.view_mut((n, n), (n, n)).copy_from(&pm);
                for i in 0..2 * n {
                    k[(i, i)] -= EPS;
                }
                if let Some(ch) = k.cholesky() {
                    break ch.l().transpose();
                }
            }
            if a.iter().all(|v| v.abs() < 1e-12) {
                break DMatrix::identity(2 * n, 2 * n);
            }
            a *= 0.9;
        };
        let mut t = Vec::with_capacity(self.len());
        rows(&x, &mut t);
        t.extend(std::iter::repeat_n(0.0, n * n));
        rows(w1, &mut t);
        rows(u1, &mut t);
        t.extend(std::iter::repeat_n(0.0, self.q));
        let inv = |mtx: &DMatrix<f64>| {
            let mut o = mtx.clone();
            for i in 0..n {
                for j in 0..o.ncols() {
                    o[(i, j)] /= self.delta[i];
                }
            }
            o
        };
        rows(bz, &mut t);
        rows(&inv(bu), &mut t);
        t.extend((0..n).map(|i| b[i] / self.delta[i]));
        if self.p > 0 {
            rows(integ.0, &mut t);
            rows(integ.1, &mut t);
            t.extend(integ.2.iter());
        }
        t
    }
}

/// Appends `mtx` row by row.
fn rows(mtx: &DMatrix<f64>, out: &mut Vec<f64>) {
    for i in 0..mtx.nrows() {
        for j in 0..mtx.ncols() {
            out.push(mtx[(i, j)]);
        }
    }
}

/// The spectral radius of `a` (its largest eigenvalue magnitude).
pub fn spectral_radius(a: &DMatrix<f64>) -> f64 {
    if a.is_empty() {
        return 0.0;
    }
    a.complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max)
}

/// `P` with `P − AᵀPA = Q` for a stable `A` (Smith's doubling:
/// `P = Σ (Aᵀ)ᵏQAᵏ`), `None` if `A` is not stable.
pub fn lyapunov(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    if spectral_radius(a) >= 1.0 {
        return None;
    }
    let mut p = q.clone();
    let mut ak = a.clone();
    for _ in 0..60 {
        let inc = ak.transpose() * &p * &ak;
        let done = inc.norm() <= 1e-13 * p.norm();
        p += inc;
        ak = &ak * &ak;
        if done {
            return Some(p);
        }
    }
    Some(p)
}
