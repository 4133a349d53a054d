"""faced as a Python user gets it: a wheel built from this tree, installed into a fresh
venv in a temporary folder, run from outside the repository.

The wheel is built with setuptools from a copy of the tree (``pip wheel --no-deps
--no-build-isolation``); the venv gets the wheel with ``--no-deps`` and reaches the
dependencies (numpy, pyzmq, websockets, OpenCV ...) through a .pth line naming the
test venv's site-packages, which holds no faced (the checkout's editable install is a
finder that a plain path line does not run).  Then: ``faced --version``, named
profiles/rigs/mappings resolve, ``faced character``, ``faced run`` streaming VMC with a
package-data profile, ``faced view`` serving the page and three.js over HTTP, and a
missing extra answered in one line.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import sysconfig
import time
import urllib.request
import zipfile
from pathlib import Path

import pytest

from faced.testing import die_with_parent

ROOT = Path(__file__).resolve().parents[2]
THREE = ROOT / "clients" / "web" / "node_modules" / "three"


def _copy_tree(dst: Path) -> None:
    for name in ("faced", "clients/web/js"):
        shutil.copytree(ROOT / name, dst / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    for name in ("pyproject.toml", "setup.py", "README.md", "clients/web/index.html", "clients/web/style.css"):
        (dst / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(ROOT / name, dst / name)
    (dst / "clients/web/node_modules").symlink_to((ROOT / "clients/web/node_modules").resolve())


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env["PYTHONUNBUFFERED"] = "1"
    return env


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    if not (THREE / "build" / "three.module.js").is_file():
        pytest.fail(f"three.js is not installed in {THREE}: run tools/setup.sh (npm ci in clients/web)")
    tmp = tmp_path_factory.mktemp("wheel")
    src, dist, venv = tmp / "src", tmp / "dist", tmp / "venv"
    _copy_tree(src)
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                            "-w", str(dist), str(src)], capture_output=True, text=True, timeout=300, env=_env())
    assert build.returncode == 0, build.stderr[-3000:]
    wheel = next(dist.glob("faced-*.whl"))
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    (site / "zz_faced_test_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    inst = subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "-q", "--no-deps",
                           str(wheel)], capture_output=True, text=True, timeout=300, env=_env())
    assert inst.returncode == 0, inst.stderr[-3000:]
    work = tmp / "elsewhere"
    work.mkdir()
    return {"wheel": wheel, "venv": venv, "py": py, "faced": venv / "bin" / "faced", "site": site, "cwd": work}


def run(inst, *args: str, env: dict | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([str(inst["faced"]), *args], capture_output=True, text=True, timeout=timeout,
                          cwd=inst["cwd"], env={**_env(), **(env or {})})


def test_the_wheel_carries_every_named_resource(installed):
    names = set(zipfile.ZipFile(installed["wheel"]).namelist())
    for want in ("faced/data/characters/arkit-pascal.toml", "faced/data/characters/example.toml",
                 "faced/data/mappings/default.toml", "faced/data/rigs/emotions.toml", "faced/data/rigs/chewing.toml",
                 "faced/data/web/index.html", "faced/data/web/style.css", "faced/data/web/js/main.js",
                 "faced/data/web/vendor/three/build/three.module.js", "faced/data/web/vendor/three/LICENSE",
                 "faced/data/web/vendor/three/examples/jsm/loaders/GLTFLoader.js", "faced/defaults.toml"):
        assert want in names, want
    # the whole import closure of three.module.js came along (it imports three.core.js)
    assert "faced/data/web/vendor/three/build/three.core.js" in names


def test_installed_faced_runs_from_its_own_files(installed):
    out = subprocess.run([str(installed["py"]), "-c", "import faced, faced.resources as r; print(faced.__file__); "
                          "print(r.find('characters', 'arkit-pascal')); print(r.web_root())"],
                         capture_output=True, text=True, cwd=installed["cwd"], env=_env(), timeout=60)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert all(str(installed["site"]) in line for line in lines), lines
    version = run(installed, "--version")
    assert version.returncode == 0 and version.stdout.startswith("faced ")


def test_profile_rig_and_mapping_names_resolve(installed):
    cfg = installed["cwd"] / "names.toml"
    cfg.write_text('[sinks.vmc]\nprofile = "arkit-pascal"\n[sinks.godot]\nkind = "vmc"\npreset = "godot"\n'
                   '[sources.rig]\nrig = "chewing"\n[sources.webcam.retarget]\nmapping = "default"\n')
    ok = run(installed, "check-config", str(cfg))
    assert ok.returncode == 0, ok.stdout + ok.stderr
    cfg.write_text('[sinks.vmc]\nprofile = "no-such-profile"\n')
    bad = run(installed, "check-config", str(cfg))
    assert bad.returncode != 0 and "arkit-pascal" in bad.stdout + bad.stderr


def test_character_writes_the_head(installed):
    out = run(installed, "character", "--out", "head.glb")
    assert out.returncode == 0, out.stderr
    assert (installed["cwd"] / "head.glb").read_bytes()[:4] == b"glTF"


def _free(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def test_run_streams_vmc_with_a_package_profile(installed):
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(20.0)
    cfg = installed["cwd"] / "run.toml"
    cfg.write_text(f'[daemon]\nrate_hz = 30\n[control]\nendpoint = "tcp://127.0.0.1:{_free(socket.SOCK_STREAM)}"\n'
                   f'[osc_input]\nport = {_free(socket.SOCK_DGRAM)}\n'
                   f'[sinks.zmq]\nendpoints = ["tcp://127.0.0.1:{_free(socket.SOCK_STREAM)}"]\n'
                   f'[sinks.vmc]\ntargets = ["127.0.0.1:{rx.getsockname()[1]}"]\nprofile = "arkit-pascal"\n'
                   '[sources.constant]\nweights = { jawOpen = 0.5 }\n')
    proc = subprocess.Popen([str(installed["faced"]), "run", "--config", str(cfg)], cwd=installed["cwd"],
                            env={**_env(), "XDG_STATE_HOME": str(installed["cwd"] / "state")},
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True,
                            preexec_fn=die_with_parent())
    try:
        from pythonosc.osc_bundle import OscBundle

        deadline = time.monotonic() + 30
        names: dict[str, float] = {}
        while time.monotonic() < deadline and names.get("JawOpen") != 0.5:
            names = {m.params[0]: m.params[1] for m in OscBundle(rx.recv(65536))
                     if m.address == "/VMC/Ext/Blend/Val"}
    finally:
        _stop(proc)
        rx.close()
    assert names.get("JawOpen") == 0.5 and "jawOpen" not in names, proc.stdout.read().decode()[-2000:]


def test_view_serves_the_page_and_threejs(installed):
    port = _free(socket.SOCK_STREAM)
    proc = subprocess.Popen([str(installed["faced"]), "view", "--port", str(port),
                             "--zmq", f"tcp://127.0.0.1:{_free(socket.SOCK_STREAM)}"], cwd=installed["cwd"],
                            env={**_env(), "XDG_CACHE_HOME": str(installed["cwd"] / "cache")},
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True,
                            preexec_fn=die_with_parent())
    try:
        base = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + 60
        while True:
            try:
                page = urllib.request.urlopen(base + "/", timeout=5).read()
                break
            except OSError:
                assert proc.poll() is None and time.monotonic() < deadline, proc.stdout.read().decode()
                time.sleep(0.2)
        assert page == (ROOT / "clients/web/index.html").read_bytes()
        for rel in ("build/three.module.js", "build/three.core.js", "examples/jsm/loaders/GLTFLoader.js", "LICENSE"):
            body = urllib.request.urlopen(f"{base}/vendor/three/{rel}", timeout=10).read()
            assert body == (THREE / rel).read_bytes(), rel
        assert urllib.request.urlopen(base + "/js/main.js", timeout=5).read() == \
            (ROOT / "clients/web/js/main.js").read_bytes()
    finally:
        _stop(proc)


def test_a_missing_extra_is_named_in_one_line(installed, tmp_path):
    shim = tmp_path / "shim" / "websockets"
    shim.mkdir(parents=True)
    # what Python raises when the package is absent
    (shim / "__init__.py").write_text(
        "raise ModuleNotFoundError(\"No module named 'websockets'\", name='websockets')\n")
    out = run(installed, "view", "--port", "0", env={"PYTHONPATH": str(shim.parent)})
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr, out.stderr
    assert "faced[viewer]" in lines[0] and "websockets" in lines[0]


def test_the_reference_config_of_the_wheel_is_the_repos_and_valid(installed):
    """A wheel has no configs/: `faced config reference` is where its user gets the reference
    (docs/service.md comments it out into /etc/faced/faced.toml); it must be the repository's
    file and pass check-config, as written and commented out."""
    ref = run(installed, "config", "reference")
    assert ref.returncode == 0, ref.stderr
    assert ref.stdout == (ROOT / "configs" / "faced.toml").read_text()
    for name, text in (("ref.toml", ref.stdout),
                       ("service.toml", "".join(f"# {ln}\n" for ln in ref.stdout.splitlines()))):
        f = installed["cwd"] / name
        f.write_text(text)
        checked = run(installed, "check-config", str(f))
        assert checked.returncode == 0 and checked.stdout == f"{f}: ok\n", checked.stdout + checked.stderr
