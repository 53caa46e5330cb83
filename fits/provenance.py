"""Where a number came from: the package version (and git commit) and the machine."""

import functools
import os
import platform
import subprocess
import sys
from importlib import metadata


@functools.lru_cache(maxsize=1)
def package_version():
    """The fiberdrop version that is running, e.g. "0.1.0+g5c9d9ce" (".dirty" when modified).

    The distribution's version, plus the git commit of the source tree the imported packages
    come from when that is a git checkout (a worktree or an editable install runs code the
    installed metadata alone does not identify).
    """
    try:
        version = metadata.version("fiberdrop")
    except metadata.PackageNotFoundError:
        version = "unknown"
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        commit = subprocess.run(["git", "-C", root, "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True, timeout=10)
        if commit.returncode != 0:
            return version
        dirty = subprocess.run(["git", "-C", root, "status", "--porcelain", "--untracked-files=no",
                                "--", "barrel", "clam3d", "fits"],
                               capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return version
    suffix = ".dirty" if dirty.stdout.strip() else ""
    return f"{version}+g{commit.stdout.strip()}{suffix}"


def machine():
    """A dict describing this machine and interpreter (for a store's runs and a report)."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:
        cpus = os.cpu_count()
    versions = {}
    for name in ("numpy", "scipy", "numba", "pandas"):
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {"host": platform.node(), "platform": platform.platform(),
            "processor": platform.machine(), "cpus": cpus,
            "python": sys.version.split()[0], **versions}
