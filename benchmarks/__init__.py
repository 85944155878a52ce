"""Side-by-side benchmarks of iblkit against its peers: ``python -m benchmarks run``.

Every workload runs in a fresh subprocess per repetition (cold cache, its own peak memory);
results go to ``benchmarks/results/<machine-tag>/`` as JSON and markdown.
"""
