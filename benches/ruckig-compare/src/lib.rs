//! Benchmarks only: see benches/replan.rs.
