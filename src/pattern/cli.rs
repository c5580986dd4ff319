//! Pattern-only runs (placeholder, filled in below).
