"""Benchmarks of sra: env and training throughput, scaling over learners, brax baseline (`python -m bench`)."""
