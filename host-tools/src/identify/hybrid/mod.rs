//! The hybrid model: the physics model plus a state-space residual
//! trained on what it leaves (`rovnet train --model hybrid`), and its
//! f64 form for evaluation.

pub mod fit;

/// The residual's capacity: the host's state-space model.
const RES_STATES: usize = 12;

/// A hybrid model in f64 and its run's state.
#[derive(Debug)]
pub struct Hybrid {
    /// The physics model.
    pub physics: dynnet::Physics<f64>,
    /// The physics model's state.
    pub state: dynnet::PhysState<f64>,
    /// The state-space model of what the physics model leaves, added to
    /// the outputs its mask selects.
    pub residual: crate::identify::state_space::HostStateSpace,
    /// The residual's state.
    pub res_state: [f64; RES_STATES],
    /// Bit `i`: the residual corrects output `i`.
    pub mask: u8,
}

impl Hybrid {
    /// Starts a run at the physics state `x0` with the previous input
    /// `u_prev`, the residual at zero.
    pub(crate) fn start(&mut self, x0: &[f64], u_prev: &[f64]) -> bool {
        self.res_state = dynnet::hybrid::residual_start();
        match self.physics.start(x0, u_prev) {
            Ok(st) => {
                self.state = st;
                true
            }
            Err(_) => false,
        }
    }

    /// One sample under the inputs `u` into `y`; `false` where the physics
    /// step or the residual does not stay finite.
    pub(crate) fn step(&mut self, u: &[f64], y: &mut [f64]) -> bool {
        dynnet::hybrid::step(
            &self.physics,
            &self.residual,
            self.mask,
            &mut self.state,
            &mut self.res_state,
            u,
            y,
        )
        .is_ok()
    }
}

impl Hybrid {
    /// The f64 form of a loaded hybrid model file.
    pub fn of<const NX: usize, const NU: usize, const H: usize, const H2: usize>(
        m: &dynnet::HybridModel<'_, NX, NU, H, H2>,
    ) -> crate::error::Result<Hybrid> {
        let physics = physics_f64(&m.physics).map_err(|e| crate::error::err!("{e}"))?;
        let residual = state_space_f64(&m.residual, m.meta.sample_time)?;
        Ok(Hybrid {
            physics,
            state: Default::default(),
            residual: *residual,
            res_state: [0.0; RES_STATES],
            mask: m.mask,
        })
    }
}

/// A loaded physics model in f64 (the file's `f32` values widened).
pub(crate) fn physics_f64(
    m: &dynnet::Physics<f32>,
) -> std::result::Result<dynnet::Physics<f64>, dynnet::physics::PhysError> {
    let mut flat = vec![0.0f32; m.param_count()];
    m.to_flat(&mut flat);
    let flat64: Vec<f64> = flat.iter().map(|v| *v as f64).collect();
    dynnet::Physics::<f64>::from_flat(m.n_inputs(), m.substeps(), m.dt() as f64, &flat64)
}

/// A loaded state-space model in f64 (the file's `f32` values widened).
pub(crate) fn state_space_f64<const NX: usize, const NU: usize, const H: usize, const H2: usize>(
    m: &dynnet::StateSpace<f32, NX, NU, H, H2>,
    dt: f32,
) -> std::result::Result<Box<crate::identify::state_space::HostStateSpace>, dynnet::NetError> {
    let mut flat = vec![0.0f32; m.param_count()];
    m.to_flat(&mut flat);
    let flat64: Vec<f64> = flat.iter().map(|v| *v as f64).collect();
    crate::identify::state_space::HostStateSpace::from_flat(m.shape(), dt as f64, &flat64)
        .map(Box::new)
}
