//! The tick: sensor validation, the model-aided estimate, dead
//! reckoning, health flags.

use crate::*;

/// Where a tick's τ comes from.
#[derive(Clone, Copy)]
enum Thrust<'a> {
    /// The operator's sticks, shaped (and heading hold).
    Sticks(&'a Sticks),
    /// Commanded by someone else, in N, N, N·m.
    Given([f32; 3]),
}

impl<'n, K: Kernels> Controller<'n, K> {
    /// One control period: stick shaping to τ, sensor validation, the
    /// model-aided estimate, dead reckoning and the health flags.
    ///
    /// ```
    /// use onboard::{flags, Config, Controller, ModelStorage, Sensors, Sticks};
    /// let model = include_bytes!("../../../firmware-sim/models/zak110.rvnt");
    /// let mut storage = ModelStorage::placeholder();
    /// let mut ctl = Controller::new(Config::ZAK110, &mut storage, model);
    /// assert!(ctl.has_model());
    /// let full_ahead = Sticks { surge: 1.0, ..Default::default() };
    /// let mut out = ctl.tick(&full_ahead, &Sensors::default());
    /// for _ in 0..50 {
    ///     // No DVL: the model carries the velocity (and says so).
    ///     out = ctl.tick(&full_ahead, &Sensors::default());
    /// }
    /// assert!(out.tau[0] > 400.0, "full surge thrust: {}", out.tau[0]);
    /// assert!(out.estimate.nu[0] > 0.5, "moving ahead: {}", out.estimate.nu[0]);
    /// assert!(out.flags & flags::DVL_STALE != 0);
    /// // A corrupt reading is rejected, never propagated.
    /// let bad = Sensors { dvl: Some([f32::NAN, 0.0, 0.0]), ..Default::default() };
    /// let out = ctl.tick(&full_ahead, &bad);
    /// assert!(out.flags & flags::DVL_REJECTED != 0);
    /// assert!(out.estimate.nu.iter().all(|v| v.is_finite()));
    /// ```
    pub fn tick(&mut self, sticks: &Sticks, sensors: &Sensors) -> Output {
        self.step(Thrust::Sticks(sticks), sensors)
    }

    /// One control period of the estimator alone, for a vehicle whose
    /// thrust someone else commands (an autopilot: the MAVLink link maps
    /// its thruster outputs to `tau`, τ_X τ_Z τ_N in N, N, N·m): sensor
    /// validation, the model-aided estimate driven by `tau`, dead
    /// reckoning and the health flags, as [`Controller::tick`] computes
    /// them from the sticks' τ. A non-finite `tau` is rejected as zero
    /// and flagged ([`flags::THRUST_REJECTED`]); [`Output::tau`] is the τ
    /// the model was driven with.
    pub fn estimate(&mut self, tau: [f32; 3], sensors: &Sensors) -> Output {
        self.step(Thrust::Given(tau), sensors)
    }

    /// The tick, with τ from the sticks or given; inlined into each
    /// caller, so that `tick` compiles as if `Given` did not exist (an
    /// image calls one of the two).
    #[inline(always)]
    fn step(&mut self, thrust: Thrust<'_>, sensors: &Sensors) -> Output {
        let c = self.config;
        let mut fl = 0u16;
        // Sensor validation: reject, never propagate. One comparison per
        // value against a finite limit (which a NaN or an infinity fails).
        // (An infinite limit becomes the largest finite one; a NaN limit
        // stays NaN and rejects every reading, as before.)
        let fin = |l: f32| if l > f32::MAX { f32::MAX } else { l };
        let (max_speed, max_rate) = (fin(c.max_speed), fin(c.max_rate));
        let dvl = match sensors.dvl {
            Some(v) if v.iter().all(|x| libm::fabsf(*x) <= max_speed) => Some(v),
            Some(_) => {
                fl |= flags::DVL_REJECTED;
                None
            }
            None => None,
        };
        let ahrs = match sensors.ahrs {
            Some(a)
                if a.attitude[2].is_finite()
                    && libm::fabsf(a.attitude[0]) <= core::f32::consts::PI
                    && libm::fabsf(a.attitude[1]) < 1.5
                    && a.rates.iter().all(|x| libm::fabsf(*x) <= max_rate) =>
            {
                Some(a)
            }
            Some(_) => {
                fl |= flags::AHRS_REJECTED;
                None
            }
            None => None,
        };
        let depth = match sensors.depth {
            Some(z) if z.is_finite() && (-10.0..=c.max_depth).contains(&z) => Some(z),
            Some(_) => {
                fl |= flags::DEPTH_REJECTED;
                None
            }
            None => None,
        };
        self.dvl_age = if dvl.is_some() {
            0.0
        } else {
            self.dvl_age + c.dt
        };
        self.ahrs_age = if ahrs.is_some() {
            0.0
        } else {
            self.ahrs_age + c.dt
        };
        if let Some(a) = ahrs {
            self.est.attitude = [a.attitude[0], a.attitude[1], wrap_pi(a.attitude[2])];
            self.est.nu[3..6].copy_from_slice(&a.rates);
        }
        let att = self.est.attitude;
        let rot = rotation(&att);
        let tau = match thrust {
            Thrust::Sticks(sticks) => self.shape(sticks, &mut fl),
            Thrust::Given(t) => {
                let t = if finite3(&t) {
                    t
                } else {
                    fl |= flags::THRUST_REJECTED;
                    [0.0; 3]
                };
                self.tau = t;
                t
            }
        };
        // The model's water-relative prediction: `net_nu` open loop (the
        // network, or the state-space model driven by thrust alone), and
        // for the state-space kind `fused_nu`, the state corrected at every
        // fix and propagated between fixes.
        let mut net_nu = [0.0f32; 6];
        let mut fused_nu: Option<[f32; 6]> = None;
        let mut have_net = false;
        let lim = |i: usize| if i < 3 { c.max_speed } else { c.max_rate };
        let started = self.started;
        // The current estimate in the body frame (updated below, after
        // the model has used it).
        let cur_b = rotate_t(&rot, &self.est.current);
        match self.model.as_mut() {
            Some(Model::Network(w, st)) => {
                if !started {
                    // Cannot fail: τ is finite and of the network's width.
                    let _ = w.reset_to_rest(st, &tau, &mut net_nu);
                }
                have_net = K::net_step(w, st, &tau, &mut net_nu).is_ok();
            }
            Some(Model::StateSpace(m, open, meas_kind)) => {
                if !started {
                    let rest = meas_kind.rest();
                    *open = rest;
                    self.fused = rest;
                }
                let f = &mut self.fused;
                if let Some(a) = ahrs {
                    // Measured states, in both: rates, and the attitude when
                    // the model has it (roll and pitch as states 6 and 7,
                    // or the gravity direction as states 6..9), never the
                    // latent states after them (fixed-size copies, not
                    // `memcpy` calls).
                    let r = a.rates;
                    match K::MEASURED.unwrap_or(*meas_kind) {
                        Measured::Gravity => {
                            let (sf, cf) = sincosf(a.attitude[0]);
                            let (st, ct) = sincosf(a.attitude[1]);
                            let g = [r[0], r[1], r[2], -st, ct * sf, ct * cf];
                            f[3..9].copy_from_slice(&g);
                            open[3..9].copy_from_slice(&g);
                        }
                        Measured::Euler => {
                            let e = [r[0], r[1], r[2], a.attitude[0], a.attitude[1]];
                            f[3..8].copy_from_slice(&e);
                            open[3..8].copy_from_slice(&e);
                        }
                        Measured::Velocities => {
                            f[3..6].copy_from_slice(&r);
                            open[3..6].copy_from_slice(&r);
                        }
                    }
                }
                if let Some(v) = dvl {
                    let g = c.fix_gain.clamp(0.0, 1.0);
                    for i in 0..3 {
                        f[i] += g * ((v[i] - cur_b[i]) - f[i]);
                    }
                }
                // Both states in one pass over the weights.
                let mut y = [0.0f32; 6];
                if K::ss_step_pair(m, f, open, &tau, &mut y, &mut net_nu).is_ok() {
                    fused_nu = Some(y);
                    have_net = true;
                }
            }
            Some(Model::Physics(m, st)) => {
                // As the state-space model with roll and pitch states: the
                // corrected and the open-loop state take the AHRS's rates
                // and attitude, the corrected one the DVL fix; both step
                // with the same force.
                let PhysStates {
                    fused: f,
                    open,
                    prev,
                } = st;
                if !started {
                    *open = [0.0; 8];
                    *f = [0.0; 8];
                    // The previous force at the start: this tick's.
                    if let Ok(now) = m.force(&tau) {
                        *prev = now;
                    }
                }
                if let Some(a) = ahrs {
                    let e = [
                        a.rates[0],
                        a.rates[1],
                        a.rates[2],
                        a.attitude[0],
                        a.attitude[1],
                    ];
                    f[3..8].copy_from_slice(&e);
                    open[3..8].copy_from_slice(&e);
                }
                if let Some(v) = dvl {
                    let g = c.fix_gain.clamp(0.0, 1.0);
                    for i in 0..3 {
                        f[i] += g * ((v[i] - cur_b[i]) - f[i]);
                    }
                }
                let mut y = [0.0f32; 6];
                if K::phys_step_pair(m, f, open, prev, &tau, &mut y, &mut net_nu).is_ok() {
                    fused_nu = Some(y);
                    have_net = true;
                }
            }
            Some(Model::Hybrid(m, st, r, rs, mask)) if K::HYBRID => {
                // The physics model as above, its measured states less the
                // residual's correction, then the correction added: the
                // residual (driven by τ alone, one state for both) steps
                // first, its outputs before the step this tick's correction.
                let PhysStates {
                    fused: f,
                    open,
                    prev,
                } = st;
                if !started {
                    *open = [0.0; 8];
                    *f = [0.0; 8];
                    *rs = [0.0; SS_CAP];
                    if let Ok(now) = m.force(&tau) {
                        *prev = now;
                    }
                }
                let mut ry = [0.0f32; 6];
                let mut corr = [0.0f32; 6];
                if K::ss_step(r, rs, &tau, &mut ry).is_ok() {
                    for i in 0..6 {
                        if *mask >> i & 1 != 0 {
                            corr[i] = ry[i];
                        }
                    }
                }
                if let Some(a) = ahrs {
                    let e = [
                        a.rates[0] - corr[3],
                        a.rates[1] - corr[4],
                        a.rates[2] - corr[5],
                        a.attitude[0],
                        a.attitude[1],
                    ];
                    f[3..8].copy_from_slice(&e);
                    open[3..8].copy_from_slice(&e);
                }
                if let Some(v) = dvl {
                    let g = c.fix_gain.clamp(0.0, 1.0);
                    for i in 0..3 {
                        f[i] += g * ((v[i] - cur_b[i] - corr[i]) - f[i]);
                    }
                }
                let mut y = [0.0f32; 6];
                if K::phys_step_pair(m, f, open, prev, &tau, &mut y, &mut net_nu).is_ok() {
                    dynnet::hybrid::correct(&mut y, &corr, *mask);
                    dynnet::hybrid::correct(&mut net_nu, &corr, *mask);
                    fused_nu = Some(y);
                    have_net = true;
                }
            }
            // (Kernels without the hybrid never build one.)
            Some(Model::Hybrid(..)) | None => fl |= flags::MODEL_INVALID,
        }
        if have_net {
            for (i, v) in net_nu.iter_mut().enumerate() {
                if !(libm::fabsf(*v) <= lim(i)) {
                    fl |= flags::ESTIMATOR_SATURATED;
                    *v = if v.is_finite() {
                        within(*v, lim(i))
                    } else {
                        0.0
                    };
                }
            }
        }
        if let Some(y) = fused_nu.as_mut() {
            for (i, v) in y.iter_mut().enumerate() {
                if !(libm::fabsf(*v) <= lim(i)) {
                    fl |= flags::ESTIMATOR_SATURATED;
                    *v = within(*v, lim(i));
                }
            }
        }
        self.started = true;
        // Linear velocity.
        let lin = match (dvl, fused_nu) {
            (Some(v), _) => {
                if have_net {
                    // Track the current as the low-passed DVL − open-loop
                    // model difference, in NED so that it survives turns.
                    let diff = rotate(
                        &rot,
                        &[v[0] - net_nu[0], v[1] - net_nu[1], v[2] - net_nu[2]],
                    );
                    // (A comparison, not `f32::max`: that is a call to `fmaxf`.)
                    let tc = if c.current_time_constant > c.dt {
                        c.current_time_constant
                    } else {
                        c.dt
                    };
                    let k = (c.dt / tc).clamp(0.0, 1.0);
                    for i in 0..3 {
                        self.est.current[i] += k * (diff[i] - self.est.current[i]);
                        self.dvl_offset[i] = v[i] - (net_nu[i] + cur_b[i]);
                    }
                }
                v
            }
            // State-space kind between fixes: the corrected state,
            // propagated by the model from the last fix.
            (None, Some(y)) => [y[0] + cur_b[0], y[1] + cur_b[1], y[2] + cur_b[2]],
            // Network between fixes: the last fix carried forward by the
            // network's predicted change.
            (None, None) if self.dvl_age <= c.dvl_timeout && have_net => [
                net_nu[0] + cur_b[0] + self.dvl_offset[0],
                net_nu[1] + cur_b[1] + self.dvl_offset[1],
                net_nu[2] + cur_b[2] + self.dvl_offset[2],
            ],
            (None, None) if self.dvl_age <= c.dvl_timeout => {
                [self.est.nu[0], self.est.nu[1], self.est.nu[2]]
            }
            (None, None) if have_net => [
                net_nu[0] + cur_b[0],
                net_nu[1] + cur_b[1],
                net_nu[2] + cur_b[2],
            ],
            (None, None) => [self.est.nu[0], self.est.nu[1], self.est.nu[2]],
        };
        if self.dvl_age > c.dvl_timeout {
            fl |= flags::DVL_STALE;
        }
        if self.ahrs_age > c.ahrs_timeout {
            fl |= flags::AHRS_STALE;
        }
        let rates = match (ahrs, fused_nu) {
            (Some(a), _) => a.rates,
            (None, Some(y)) => [y[3], y[4], y[5]],
            (None, None) if have_net => [net_nu[3], net_nu[4], net_nu[5]],
            (None, None) => [self.est.nu[3], self.est.nu[4], self.est.nu[5]],
        };
        self.est.nu = [lin[0], lin[1], lin[2], rates[0], rates[1], rates[2]];
        // Dead reckoning.
        let v_ned = rotate(&rot, &lin);
        for i in 0..3 {
            self.est.position[i] += c.dt * v_ned[i];
        }
        if let Some(z) = depth {
            self.est.position[2] = z;
        }
        Output {
            tau,
            estimate: self.est,
            flags: fl,
        }
    }
}
