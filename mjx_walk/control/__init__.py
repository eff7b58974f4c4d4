"""The paper's walking controller as pure JAX laws (no imports from the edges)."""
