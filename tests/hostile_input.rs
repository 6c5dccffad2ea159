//! Hostile input and faults (placeholder, filled below).
