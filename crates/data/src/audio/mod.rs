//! Speech features aligned to motion frames (SPEC 3.2).
