//! Nothing but the benchmarks that need both the worker and the
//! coordinator (`cargo bench -p sppm-benches --bench photons`); the
//! scripts beside this file drive the binaries (`report.sh` writes the
//! figures of BENCHMARKS.md).
