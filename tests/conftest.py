"""Shared fixtures: the real tools the glTF tests check against.

- ``gltf_validator``: the Khronos glTF validator (npm package ``gltf-validator``, run through
  Node by ``tests/tools/gltf_validate.js``). ``.ci/run`` installs it into ``.ci/node``; when it
  is missing there and npm is on PATH, the fixture installs it the same way.
- ``blender``: headless Blender importing glTF files (``tests/tools/blender_gltf.py``). The
  Debian package's glTF importer needs numpy in Blender's Python; when that Python lacks it,
  the fixture lends it the test interpreter's numpy (same Python minor version).

Each skips with a message naming what to install only when the tool cannot be run. Every call
takes a batch of files, so a test module starts Node or Blender once.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest
from hypothesis import settings as hypothesis_settings

# Property tests draw the same examples on every run (the suite gates what lands: a run must
# not fail on an example no earlier run drew); `HYPOTHESIS_PROFILE=explore python -m pytest`
# draws fresh ones to look for new cases.
hypothesis_settings.register_profile("ci", derandomize=True)
hypothesis_settings.register_profile("explore", derandomize=False)
hypothesis_settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

# OpenBLAS's threads, one per core, cost far more than they give on the small solves the
# suite runs, most of all beside another busy worker on the 2-core machine (`armatura face
# solve` of 40 frames: 12-14 s with them, 2.5 s with one). One thread, here (numpy is not
# imported yet) and in every command the tests start (they inherit the environment), unless
# the shell sets a number; tests/app/test_demo.py measures the demo with the shell's setting.
if "OPENBLAS_NUM_THREADS" not in os.environ:
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    os.environ["ARMATURA_TESTS_SET_OPENBLAS_NUM_THREADS"] = "1"

# A shell without job control starts background jobs (`.ci/run &`) with SIGINT ignored, and
# children inherit that: a Python child then never sees Ctrl-C, and the tests that press it
# (`armatura view`, `serve`, `net simulate`) would wait on it. The suite runs as from a terminal.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

ROOT = Path(__file__).resolve().parents[1]
TOOLS = ROOT / "tests" / "tools"
NODE_PREFIX = ROOT / ".ci" / "node"
VALIDATOR = "gltf-validator@2.0.0-dev.3.10"
THREE = "three@0.187.0"  # tests/io/test_bvh_threejs.py
#: both in one command: `npm install --no-save` of one package removes the other (.ci/run)
NODE_PACKAGES = (VALIDATOR, THREE)
INSTALL_VALIDATOR = "npm install --prefix .ci/node --no-save --silent " + " ".join(NODE_PACKAGES)


class Validator:
    """Runs the Khronos glTF validator on many files in one Node process."""

    def __init__(self, node: str, modules: Path) -> None:
        self.node = node
        self.modules = modules

    def reports(self, paths: Sequence[Path]) -> dict[Path, dict[str, Any]]:
        """The validator's JSON report of each file."""
        if not paths:
            return {}
        cmd = [self.node, str(TOOLS / "gltf_validate.js"), str(self.modules), *map(str, paths)]
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=600, check=False)
        if done.returncode != 0:
            raise RuntimeError(f"gltf-validator failed:\n{done.stderr[-4000:]}")
        raw = json.loads(done.stdout)
        return {Path(p): raw[str(p)] for p in paths}

    @staticmethod
    def problems(report: dict[str, Any]) -> list[str]:
        """Error and warning messages of one report (empty when the file is clean)."""
        if "error" in report:
            return [report["error"]]
        issues = report["issues"]
        if issues["numErrors"] == 0 and issues["numWarnings"] == 0:
            return []
        return [
            f"{m['code']} ({'error' if m['severity'] == 0 else 'warning'}) at "
            f"{m.get('pointer', '?')}: {m['message']}"
            for m in issues["messages"]
            if m["severity"] <= 1
        ] or [f"{issues['numErrors']} errors, {issues['numWarnings']} warnings"]


@pytest.fixture(scope="session")
def gltf_validator() -> Validator:
    """The Khronos glTF validator (skips when Node.js or the npm package is unavailable)."""
    node = shutil.which("node")
    if node is None:
        pytest.skip(f"Node.js not found: install Node.js (>= 18) and run `{INSTALL_VALIDATOR}`")
    modules = NODE_PREFIX / "node_modules"
    if not (modules / "gltf-validator" / "package.json").exists():
        npm = shutil.which("npm")
        if npm is None:
            pytest.skip(
                f"gltf-validator not installed and npm not found: run `{INSTALL_VALIDATOR}`"
            )
        done = subprocess.run(
            [npm, "install", "--prefix", str(NODE_PREFIX), "--no-save", "--silent", *NODE_PACKAGES],
            capture_output=True,
            text=True,
            timeout=300,
            check=False,
        )
        if done.returncode != 0:
            pytest.skip(f"cannot install {VALIDATOR} ({done.stderr.strip()[-300:]})")
    return Validator(node, modules)


class Blender:
    """Runs Blender headless on a script with arguments."""

    def __init__(self, executable: str, env: dict[str, str]) -> None:
        self.executable = executable
        self.env = env

    def run(self, script: Path, *args: str, timeout: float = 600) -> None:
        cmd = [self.executable, "-b", "--factory-startup", "--python-exit-code", "1"]
        cmd += ["--python", str(script), "--", *args]
        done = subprocess.run(
            cmd, capture_output=True, text=True, timeout=timeout, env=self.env, check=False
        )
        if done.returncode != 0:
            raise RuntimeError(f"Blender failed ({done.returncode}):\n{done.stdout[-4000:]}")

    def import_gltf(self, requests: list[dict[str, Any]], work: Path) -> dict[str, Any]:
        """Import each ``{"path", "fps", "frames"}`` (see tests/tools/blender_gltf.py)."""
        request, result = work / "blender_in.json", work / "blender_out.json"
        request.write_text(json.dumps(requests))
        self.run(TOOLS / "blender_gltf.py", str(request), str(result))
        out: dict[str, Any] = json.loads(result.read_text())
        failed = {p: r["error"] for p, r in out.items() if "error" in r}
        if failed:
            raise RuntimeError("Blender could not import:\n" + "\n".join(failed.values()))
        return out

    def make_rigify(self, work: Path) -> Path:
        """Blender's Rigify human, animated and exported (see tests/tools/blender_rigify.py):
        the folder holding ``rig_zup.bvh``, ``rig.glb`` and ``pose.json``."""
        out = work / "rigify"
        self.run(TOOLS / "blender_rigify.py", "make", str(out))
        return out

    def import_bvh(self, requests: list[dict[str, Any]], work: Path) -> dict[str, Any]:
        """Import each ``{"path"}`` with Blender's BVH importer (tests/tools/blender_rigify.py)."""
        request, result = work / "blender_bvh_in.json", work / "blender_bvh_out.json"
        request.write_text(json.dumps(requests))
        self.run(TOOLS / "blender_rigify.py", "import-bvh", str(request), str(result))
        out: dict[str, Any] = json.loads(result.read_text())
        failed = {p: r["error"] for p, r in out.items() if "error" in r}
        if failed:
            raise RuntimeError("Blender could not import:\n" + "\n".join(failed.values()))
        return out


def _blender_has_numpy(executable: str, env: dict[str, str]) -> bool:
    cmd = [executable, "-b", "--factory-startup", "--python-exit-code", "1"]
    cmd += ["--python-expr", "import numpy"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env, check=False)
    return done.returncode == 0


@pytest.fixture(scope="session")
def blender(tmp_path_factory: pytest.TempPathFactory) -> Blender:
    """Headless Blender with a working glTF importer (skips when it cannot be run)."""
    executable = shutil.which("blender")
    if executable is None:
        pytest.skip("Blender not found: install it (Debian: apt-get install blender)")
    env = dict(os.environ)
    if not _blender_has_numpy(executable, env):
        import numpy

        shim = tmp_path_factory.mktemp("blender_numpy")
        package = Path(numpy.__file__).resolve().parent
        for name in (package.name, package.name + ".libs"):
            if (package.parent / name).exists():
                (shim / name).symlink_to(package.parent / name)
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(shim), env.get("PYTHONPATH")]))
        if not _blender_has_numpy(executable, env):
            pytest.skip(
                "Blender's glTF importer needs numpy in Blender's Python "
                f"(Debian: apt-get install python3-numpy); Python {sys.version_info[:2]}'s "
                "numpy does not load there"
            )
    return Blender(executable, env)
