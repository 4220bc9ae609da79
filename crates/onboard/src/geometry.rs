//! The small f32 geometry the controller needs: limits, angle wrapping,
//! `sincosf`, rotations between the body frame and NED.

/// `v` limited to ±|l| (±0 for a NaN limit). Unlike `f32::clamp`, it
/// cannot panic on a configuration whose limit is negative or NaN.
pub(crate) fn within(v: f32, l: f32) -> f32 {
    let l = if l.is_nan() { 0.0 } else { libm::fabsf(l) };
    if v > l {
        l
    } else if v < -l {
        -l
    } else {
        v
    }
}

/// An angle wrapped to [−π, π).
pub fn wrap_pi(a: f32) -> f32 {
    let two_pi = 2.0 * core::f32::consts::PI;
    let q = (a + core::f32::consts::PI) / two_pi;
    // Already in range (the common case): `floor(q)` is 0 and `w` is `a`,
    // without libm's software `floorf`.
    if (0.0..1.0).contains(&q) {
        return a;
    }
    let w = a - two_pi * libm::floorf(q);
    if w.is_finite() {
        w
    } else {
        0.0
    }
}

pub(crate) fn finite3(v: &[f32; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// `sin x` and `cos x` in `f32` for |x| ≤ 2π: Cody–Waite reduction to
/// [−π/4, π/4] and minimax polynomials, max error ≈ 1 ulp (test
/// `sincos_accuracy`). Written here because `libm::sinf` computes in `f64`,
/// which a Cortex-M4F (single-precision FPU) emulates in software (~10× the
/// instructions), and `micromath`'s ≈1e-3 error is too coarse for dead
/// reckoning.
#[inline(always)]
pub fn sincosf(x: f32) -> (f32, f32) {
    if !x.is_finite() {
        return (f32::NAN, f32::NAN);
    }
    const FRAC_2_PI: f32 = core::f32::consts::FRAC_2_PI;
    // π/2 split in three parts so that k·(π/2) is exact for |k| < 2^8.
    const P1: f32 = 1.570_312_5;
    const P2: f32 = 4.837_513e-4;
    const P3: f32 = 7.549_79e-8;
    // `roundf` (half away from zero) by a conversion to an integer,
    // which truncates: what libm's `roundf` computes, without its
    // bit-twiddling `trunc` (exact while |v| < 2^23; libm beyond).
    let v = x * FRAC_2_PI;
    let k = if libm::fabsf(v) < 8_388_608.0 {
        let half = 0.5 - 0.25 * f32::EPSILON;
        (v + if v < 0.0 { -half } else { half }) as i32 as f32
    } else {
        libm::roundf(v)
    };
    let r = ((x - k * P1) - k * P2) - k * P3;
    let r2 = r * r;
    // sin and cos on [−π/4, π/4] (Taylor/minimax, error < 1e-7 there).
    let s = r + r
        * r2
        * (-1.666_666_6e-1 + r2 * (8.333_331e-3 + r2 * (-1.980_741e-4 + r2 * 2.601_903e-6)));
    let c =
        1.0 - 0.5 * r2 + r2 * r2 * (4.166_664_6e-2 + r2 * (-1.388_731_6e-3 + r2 * 2.443_315_7e-5));
    match (k as i32) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// The rotation `R(φ,θ,ψ)` (body → NED), row major.
pub fn rotation(att: &[f32; 3]) -> [[f32; 3]; 3] {
    let (sf, cf) = sincosf(att[0]);
    let (st, ct) = sincosf(att[1]);
    let (sp, cp) = sincosf(att[2]);
    [
        [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
        [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
        [-st, ct * sf, ct * cf],
    ]
}

/// The matrix–vector product `R·v` (with [`rotation`]'s matrix: body → NED).
pub fn rotate(r: &[[f32; 3]; 3], v: &[f32; 3]) -> [f32; 3] {
    [
        r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
        r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
        r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
    ]
}

/// The product `Rᵀ·v` of the transpose (with [`rotation`]'s matrix: NED → body).
pub fn rotate_t(r: &[[f32; 3]; 3], v: &[f32; 3]) -> [f32; 3] {
    [
        r[0][0] * v[0] + r[1][0] * v[1] + r[2][0] * v[2],
        r[0][1] * v[0] + r[1][1] * v[1] + r[2][1] * v[2],
        r[0][2] * v[0] + r[1][2] * v[1] + r[2][2] * v[2],
    ]
}

/// `R(φ,θ,ψ)·v` (body → NED).
pub fn body_to_ned(att: &[f32; 3], v: &[f32; 3]) -> [f32; 3] {
    rotate(&rotation(att), v)
}

/// `Rᵀ·v` (NED → body).
pub fn ned_to_body(att: &[f32; 3], v: &[f32; 3]) -> [f32; 3] {
    rotate_t(&rotation(att), v)
}
