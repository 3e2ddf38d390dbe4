//! The terminal operator console (ratatui) over the actions engine.
