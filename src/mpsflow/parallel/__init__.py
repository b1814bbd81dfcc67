"""Runs beyond one process: the domain decomposition (:mod:`.partition`)."""
