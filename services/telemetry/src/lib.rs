//! devvfs telemetry: metrics files (CSV and TensorBoard event files), MCAP recordings of
//! evaluation episodes, and replay of those recordings into filmstrips and plots.
