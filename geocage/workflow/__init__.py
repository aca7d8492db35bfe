"""The pipeline: parameters, task graph, content-hashed store and code identity, execution, status, provenance."""
