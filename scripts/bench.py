"""Benchmark the twin, the exact engine and an RK45 baseline; prints ratios from one run.

    python scripts/bench.py [--quick] [--out DIR]     (same as `spindle-twin bench`)
"""

from twin.cli.run import bench

if __name__ == "__main__":
    bench()
