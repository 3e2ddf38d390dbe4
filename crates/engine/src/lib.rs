//! The actions engine: one typed action per operation, one engine that owns the sessions.
