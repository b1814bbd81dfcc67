"""Performance: ``mpsflow bench`` (:mod:`~mpsflow.perf.bench`), the allocator setting of a
run (:mod:`~mpsflow.perf.allocator`) and the guard of numba's kernel cache
(:mod:`~mpsflow.perf.kernel_cache`)."""
