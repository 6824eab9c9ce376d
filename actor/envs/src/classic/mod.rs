//! The closed-form classic-control environments: CartPole, Pendulum and MountainCar.

pub mod classic_control;
pub mod mountain_car;
