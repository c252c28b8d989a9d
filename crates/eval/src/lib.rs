//! # dyad-eval — metrics, evaluation runs and tables (SPEC 7)
//!
//! Not built yet: the evaluation issue adds the metrics (FPD, FDD, BA, Div, Dyn, Foot.Slid,
//! Interaction Div, Inf.Time). Until then this crate is empty on purpose and nothing depends
//! on it.
