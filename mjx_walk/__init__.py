"""mjx_walk: the ground-push humanoid walking controller as a batched MJX experiment engine.

Importing the package imports nothing heavy (``mjx-walk --help`` answers at once); JAX and MuJoCo
come with ``mjx_walk.engine`` and the modules it uses.
"""

__version__ = "0.1.0"
