"""Scene-agnostic adversarial-training machinery (thesis ch. 5): single-agent views of a multi-agent scene with
the other side frozen, and a process proxy for simulators that allow one instance per process."""

from toolkit.adversarial.subproc import SubprocParallelEnv
from toolkit.adversarial.views import FrozenOthersEnv, load_frozen

__all__ = ["FrozenOthersEnv", "SubprocParallelEnv", "load_frozen"]
