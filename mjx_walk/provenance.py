"""Where a result came from: installed versions and the git revision of the source tree."""

from __future__ import annotations

import subprocess
from pathlib import Path


def versions() -> dict:
    """Versions of python and of the packages a result depends on (``None``: not installed)."""
    import importlib.metadata as md
    import platform

    out = {"python": platform.python_version()}
    for mod, dist in (("mujoco", "mujoco"), ("mjx", "mujoco-mjx"), ("jax", "jax"),
                      ("jaxlib", "jaxlib"), ("numpy", "numpy"), ("pyarrow", "pyarrow"),
                      ("mjx_walk", "mjx_walk")):
        try:
            out[mod] = md.version(dist)
        except md.PackageNotFoundError:
            out[mod] = None
    if out["mjx_walk"] is None:  # run from a source tree (PYTHONPATH), not installed
        import mjx_walk

        out["mjx_walk"] = mjx_walk.__version__
    return out


def git_revision() -> dict:
    """The source tree's git revision and whether tracked files differ from it (read only:
    ``--no-optional-locks``, so that no ``.git/index.lock`` is made in the package's tree)."""
    here = Path(__file__).resolve().parent
    info: dict = {"revision": None, "dirty": None}
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True,
                             timeout=10)
        if rev.returncode == 0:
            info["revision"] = rev.stdout.strip()
            st = subprocess.run(["git", "--no-optional-locks", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                                capture_output=True, text=True, timeout=10)
            if st.returncode == 0:
                info["dirty"] = bool(st.stdout.strip())
    except (OSError, subprocess.SubprocessError):
        pass
    return info
