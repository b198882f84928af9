# Benchmarks: see bench_engine.cpp
