"""Run a repository script (an example or a benchmark) in a child Python, as a user would."""

import os
import subprocess
import sys
from pathlib import Path


def run_script(script: Path, *args: str, timeout: int = 600, check: bool = True) -> subprocess.CompletedProcess:
    """``python script args`` with the software renderer; with ``check``, a non-zero exit fails the
    test with the end of the child's output."""
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    result = subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True, env=env, timeout=timeout)
    if check:
        assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-4000:]
    return result


def load_script(script: Path, name: str):
    """The script imported as module ``name`` (its functions, without running its main)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, script)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module
