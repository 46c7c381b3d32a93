"""latent_gym: latent action spaces in ordinary Gymnasium loops.

Importing the package registers every environment id under the ``latent_gym/`` namespace, and the
adapters of third-party suites under ``latent_gym_third_party/`` (none of the suites is imported).
"""

import os as _os

# MuJoCo picks its GL backend when it is first imported; without a display, software EGL
# is the backend that works headless.
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
    _os.environ["MUJOCO_GL"] = "egl"

__version__ = "0.1.0"


def _one_torch_thread_in_forked_children() -> None:
    # A process forked after torch ran multi-threaded ops (AsyncVectorEnv's default start
    # method on Linux) deadlocks on its first parallel op; one thread per sub-env avoids it.
    import sys

    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(1)


_os.register_at_fork(after_in_child=_one_torch_thread_in_forked_children)

from latent_gym._lazy import lazy_exports  # noqa: E402
from latent_gym.envs import make_expert, register_all_envs  # noqa: E402
from latent_gym.latent_envs import register_latent_envs  # noqa: E402
from latent_gym.third_party import register_third_party_envs  # noqa: E402

register_all_envs()
register_latent_envs()  # after the tasks: one latent_gym/Latent-<Task> id per task id
register_third_party_envs()

# latent_gym.load(path): any checkpoint; on first use, so `import latent_gym` loads no torch.
__getattr__ = lazy_exports(__name__, {"load": "loading"})

__all__ = ["__version__", "load", "make_expert", "register_all_envs", "register_latent_envs", "register_third_party_envs"]
