"""The ament_python layout: ``colcon build`` the package (the compiled
kernel included), then the lookup ``ros2 run`` does: the ament index finds
the package prefix, and ``<prefix>/lib/gough_dk_ros/dk_node`` is an
executable that starts the node and exits cleanly on SIGINT."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
DOMAIN = 63  # this file's own DDS domain
PACKAGE = "gough_dk_ros"
SOURCES = ("package.xml", "setup.py", "setup.cfg", "pyproject.toml", "README.md", "resource", "gough_dk_ros", "msg_adapters", "config")


def _colcon() -> list[str]:
    try:
        import colcon_core  # noqa: F401
        import colcon_ros  # noqa: F401
    except ImportError as exc:
        pytest.skip(f"colcon is not installed ({exc}); pip install colcon-common-extensions (in the 'ros' extra)")
    return [sys.executable, "-c", "import sys; from colcon_core.command import main; sys.argv[0] = 'colcon'; sys.exit(main())"]


@pytest.fixture(scope="module")
def install(tmp_path_factory) -> Path:
    """A colcon workspace with a copy of the package, built; its install base."""
    colcon = _colcon()
    ws = tmp_path_factory.mktemp("ws")
    src = ws / "src" / PACKAGE
    src.mkdir(parents=True)
    # no built kernel either: colcon must build it
    ignore = shutil.ignore_patterns("__pycache__", "*.egg-info", "*.pyc", "*.so")
    for name in SOURCES:
        path = REPO / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=ignore)
        elif path.exists():
            shutil.copy2(path, src / name)
    env = dict(os.environ, COLCON_HOME=str(ws / ".colcon"))
    cmd = [*colcon, "--log-base", str(ws / "log"), "build", "--base-paths", str(ws / "src"),
           "--build-base", str(ws / "build"), "--install-base", str(ws / "install"), "--event-handlers", "console_direct-"]
    res = subprocess.run(cmd, cwd=ws, env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, f"colcon build failed:\n{res.stdout}\n{res.stderr}"
    # every folder of the package is declared (setuptools warned "Package would be ignored" for data/)
    assert "would be ignored" not in res.stdout + res.stderr, res.stdout + res.stderr
    return ws / "install"


def _sourced(install: Path, command: str, **kwargs) -> subprocess.Popen:
    """Run ``command`` in bash after sourcing the workspace's setup.bash."""
    env = {k: v for k, v in os.environ.items() if k not in ("AMENT_PREFIX_PATH", "PYTHONPATH")}
    env.update(ROS_DOMAIN_ID=str(DOMAIN), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    script = f"source {install}/setup.bash && {command}"
    # cwd outside the source tree, so that Python imports the installed copy
    return subprocess.Popen(["bash", "-c", script], env=env, cwd=install, text=True, start_new_session=True, **kwargs)


def test_ament_index_finds_the_package_and_its_executables(install):
    prefix = install / PACKAGE
    code = (
        "from ament_index_python import get_package_prefix, get_package_share_directory; "
        f"print(get_package_prefix('{PACKAGE}')); print(get_package_share_directory('{PACKAGE}')); "
        "import gough_dk_ros, msg_adapters; print(gough_dk_ros.__file__); print(msg_adapters.__file__); "
        "from gough_dk_ros import native; print(native._kernel.__file__); assert native._kernel is not None, native.status()"
    )
    p = _sourced(install, f'"{sys.executable}" -c "{code}"', stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 0, err
    found_prefix, share, core, adapters, compiled = out.split()
    assert Path(found_prefix) == prefix
    assert (Path(share) / "package.xml").is_file()
    for mod in (core, adapters, compiled):  # the installed copy (the kernel built by colcon), not the source tree
        assert Path(mod).is_relative_to(prefix), mod
    for exe in ("dk_node", "dk_managed_node", "sim_legs", "gough-dk"):
        path = prefix / "lib" / PACKAGE / exe
        assert path.is_file() and os.access(path, os.X_OK), path
    config = sorted(p.name for p in (REPO / "config").glob("*.yaml")) if (REPO / "config").is_dir() else []
    assert sorted(p.name for p in (Path(share) / "config").glob("*.yaml")) == config


def test_dk_node_from_the_prefix_starts_and_exits_cleanly_on_sigint(install):
    exe = install / PACKAGE / "lib" / PACKAGE / "dk_node"
    p = _sourced(install, f"exec {exe} --ros-args -p initial_pose:=[0.0,0.0,0.512414,0.0,0.0,0.0,1.0]",
                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(p.stdout.readline, "")), daemon=True)
    reader.start()
    deadline = time.monotonic() + 60
    started = lambda: any("stopped until the first valid sample" in line for line in lines)  # noqa: E731
    while not started() and time.monotonic() < deadline and p.poll() is None:
        time.sleep(0.05)
    try:
        assert started(), "".join(lines)
        p.send_signal(signal.SIGINT)
        assert p.wait(timeout=20) == 0, "".join(lines)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
