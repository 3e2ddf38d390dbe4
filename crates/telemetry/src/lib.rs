//! The telemetry interface: no-op, in-memory and Rerun sinks for robot links, images, models and metrics.
