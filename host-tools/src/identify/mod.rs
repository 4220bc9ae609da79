//! Identification: the cost and exact gradient of each model kind
//! ([`network`], [`state_space`]), the one trainer over them
//! ([`trainer`], with [`bfgs`]), the ARX baseline ([`arx`]), and the fit
//! from data to a model file ([`fit`]).

pub mod arx;
pub mod bfgs;
pub mod fit;
pub mod network;
pub mod state_space;
pub mod trainer;
