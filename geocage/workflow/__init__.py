"""The pipeline: parameters, task graph, content-hashed store and code identity, selection,
scheduling, execution, publishing, status, provenance, Dask worker checks."""
