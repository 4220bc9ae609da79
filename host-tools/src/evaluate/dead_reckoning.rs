//! Dead reckoning: NED positions from body velocities and attitude.

/// Dead reckoning: NED positions from body linear velocities and attitude
/// (trapezoidal rule on `ṗ = R(Θ)·v`), starting at `p0`.
pub fn dead_reckon(
    t: &[f64],
    p0: [f64; 3],
    attitude: &[[f64; 3]],
    v_body: &[[f64; 3]],
) -> Vec<[f64; 3]> {
    let mut p = p0;
    let mut out = Vec::with_capacity(t.len());
    let ned = |k: usize| {
        dynamics::kinematics::body_to_ned(
            attitude[k][0],
            attitude[k][1],
            attitude[k][2],
            &v_body[k],
        )
    };
    for k in 0..t.len() {
        if k > 0 {
            let (a, b) = (ned(k - 1), ned(k));
            let dt = t[k] - t[k - 1];
            for i in 0..3 {
                p[i] += 0.5 * dt * (a[i] + b[i]);
            }
        }
        out.push(p);
    }
    out
}
