//! Benchmarks only: see `benches/fusion.rs`.
