"""aced: ACED, the actor-critic with generalized energy distance (NeurIPS 2020), in pure NumPy.

import aced_cli
result = aced_cli.train(env="Pendulum-v1", steps=12_000, learning_starts=1_000)
policy = aced_cli.load_policy(result.run_dir / "best.npz")
action = policy(obs)
"""

__version__ = "0.1.0"

from .training import runtime as _runtime  # noqa: E402  (light: no NumPy)

# before anything loads NumPy: an OPENBLAS_CORETYPE this CPU cannot run would stop the process with SIGILL
# at the first matrix product (runtime.py says which and why)
_runtime.leave_out_unrunnable_kernels()

from . import fast as _fast  # noqa: E402

# nn.py and ged.py are plain NumPy. With numba installed (aced-cli[fast]) and ACED_NUMBA not 0,
# their few hot primitives run as compiled loops with the same results bit for bit: this is the
# one place that swaps them in (fast.py says which and how).
_fast.install()


def train(*args, **kwargs):
    """Run a training from Python; see ``aced_cli.training.trainer.train``."""
    from .training.trainer import train as _train

    return _train(*args, **kwargs)


def resume(*args, **kwargs):
    """Continue a run from its checkpoint; see ``aced_cli.training.resume.resume``."""
    from .training.resume import resume as _resume

    return _resume(*args, **kwargs)


def load_policy(*args, **kwargs):
    """The policy of a checkpoint as a callable obs -> action; see ``aced_cli.training.checkpoint.load_policy``."""
    from .training.checkpoint import load_policy as _load_policy

    return _load_policy(*args, **kwargs)


__all__ = ["train", "resume", "load_policy", "__version__"]
