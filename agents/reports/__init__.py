"""Generated reports (paper reproduction, benchmarks)."""
