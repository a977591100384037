"""Runs the benchmark report: python bench/run.py [--quick] [--out DIR] (same as `verletpp bench`)."""

import sys

from verletpp.bench import main

if __name__ == "__main__":
    sys.exit(main())
