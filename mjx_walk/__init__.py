"""mjx_walk: the ground-push humanoid walking controller as a batched MJX experiment engine."""

import contextlib as _contextlib
import io as _io

# mujoco.mjx prints "Failed to import warp" to stdout when NVIDIA Warp is absent (it is not
# needed: we use the JAX implementation). Import it once here with that print swallowed.
with _contextlib.redirect_stdout(_io.StringIO()):
    import mujoco.mjx  # noqa: F401

__version__ = "0.1.0"
