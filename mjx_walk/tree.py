"""Immutable pytree dataclasses: every field is a pytree child (data), updated with ``.replace``."""

import dataclasses

import jax


def pytree(cls):
    """Make ``cls`` a frozen dataclass registered as a JAX pytree with all fields as data."""
    cls = dataclasses.dataclass(frozen=True)(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    jax.tree_util.register_dataclass(cls, data_fields=names, meta_fields=[])
    cls.replace = dataclasses.replace
    return cls
