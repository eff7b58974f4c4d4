"""Provenance: the versions a result depends on and the source revision."""

import importlib.metadata as md

from mjx_walk import provenance


def test_versions_match_the_installed_distributions():
    v = provenance.versions()
    assert v["mujoco"] == md.version("mujoco") and v["jax"] == md.version("jax")
    assert v["mjx"] == md.version("mujoco-mjx")
    assert v["mjx_walk"]


def test_git_revision_is_a_hash_or_none():
    g = provenance.git_revision()
    assert g["revision"] is None or (len(g["revision"]) == 40 and isinstance(g["dirty"], bool))
