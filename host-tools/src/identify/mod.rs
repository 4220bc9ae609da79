//! Identification: the cost and exact gradient of each model kind
//! ([`network`], [`state_space`], [`physics`]), the one trainer over them
//! ([`trainer`], with [`bfgs`]) and the free-run windows it trains on
//! ([`window`]), the ARX baseline ([`arx`]), the fit from data to a model
//! file ([`fit`]) by a [`recipe`], and whether the data suffice
//! ([`sufficiency`]); the model file loaded in f64 ([`model`], each
//! family's runs in [`runtime`], the network's start in [`start`]), its
//! scores ([`metrics`]) and
//! boundedness check ([`mod@stability`]), which the fit and the evaluation
//! both run.

pub mod arx;
pub mod bfgs;
pub mod fit;
pub mod hybrid;
pub mod metrics;
pub mod model;
pub mod network;
pub mod physics;
pub mod recipe;
pub mod runtime;
pub mod stability;
pub mod start;
pub mod state_space;
pub mod sufficiency;
pub mod trainer;
pub mod window;

/// A standard normal draw (Box–Muller, two uniforms per draw): the
/// seeded initialisations' one source of normal values.
pub(crate) fn normal(rng: &mut rand_chacha::ChaCha8Rng) -> f64 {
    use rand::Rng;
    let (a, b): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random::<f64>());
    (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
}

#[cfg(test)]
mod tests;
