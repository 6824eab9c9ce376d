//! devvfs orchestrator: a job spec (YAML) becomes a plan (a DAG of runs) that a launcher
//! executes into a job folder, watched through a gRPC status service.

pub mod job;
pub mod k8s;
pub mod launcher;
pub mod plan;
pub mod report;
pub mod service;
pub mod slurm;
pub mod spec;
pub mod success;
