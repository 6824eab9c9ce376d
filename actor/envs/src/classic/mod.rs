//! The closed-form classic-control environments: CartPole and Pendulum.

pub mod classic_control;
