"""`pip install .` in a fresh virtual environment builds and installs cdacn, and `import cdacn`
then works from any folder (docs/python.md, "Install"). The test builds a copy of the tree's
sources, as an sdist would hold them, in a temporary folder: nothing is written into the tree.

The copy's build reuses the objects of the tree's own build through ccache when scripts/setup.sh
made them (read only: .ccache/ is not changed); without them it compiles everything (minutes)."""
import os
import pathlib
import shutil
import subprocess
import sys
import textwrap

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
# What the package is built from (pyproject.toml's sdist holds these and nothing it needs is
# elsewhere: a missing file here is a missing file in a user's sdist build).
SOURCES = ["pyproject.toml", "CMakeLists.txt", "README.md", "src", "python", "bench/reference.py"]


def copy_sources(dest: pathlib.Path) -> None:
    for name in SOURCES:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            (dest / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / name)


def build_environment(tree: pathlib.Path) -> dict:
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)          # the installed package, not build/python
    env["CMAKE_GENERATOR"] = "Unix Makefiles"  # as scripts/setup.sh builds: same compile commands
    # The compiler the tree's build used (pip's build would take Python's, another name for
    # it, and ccache would not know the objects).
    cmake_cache = ROOT / "build" / "CMakeCache.txt"
    if cmake_cache.is_file():
        for line in cmake_cache.read_text().splitlines():
            if line.startswith("CMAKE_CXX_COMPILER:"):
                env["CXX"] = line.split("=", 1)[1]
    cache = ROOT / ".ccache"
    if shutil.which("ccache") and cache.is_dir():
        env["CMAKE_CXX_COMPILER_LAUNCHER"] = ";".join([
            "env", f"CCACHE_DIR={cache}", f"CCACHE_BASEDIR={tree}", "CCACHE_NOHASHDIR=1",
            "CCACHE_READONLY=1", "ccache"])
    return env


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """A fresh venv over Debian's python3 (its numpy) with `pip install .` of a copy of the tree."""
    base = tmp_path_factory.mktemp("pip")
    tree, venv = base / "cdacn", base / "venv"
    copy_sources(tree)
    subprocess.run(["/usr/bin/python3", "-m", "venv", "--system-site-packages", str(venv)],
                   check=True)
    log = base / "pip.log"
    with open(log, "w") as out:
        done = subprocess.run(
            [str(venv / "bin" / "python"), "-m", "pip", "install", "--disable-pip-version-check",
             "-v", f"--config-settings=build-dir={tree / 'build'}", str(tree)],
            cwd=base, env=build_environment(tree), stdout=out, stderr=subprocess.STDOUT,
            timeout=3600)
    if done.returncode != 0:
        pytest.fail(f"pip install . failed ({done.returncode}):\n" + log.read_text()[-4000:])
    return venv, base


def run_python(venv: pathlib.Path, cwd: pathlib.Path, code: str) -> str:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    done = subprocess.run([str(venv / "bin" / "python"), "-c", textwrap.dedent(code)],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_import_works_from_any_folder(installed, tmp_path):
    venv, _ = installed
    out = run_python(venv, tmp_path, """
        import cdacn, os
        print(os.path.realpath(cdacn.__file__))
        env = cdacn.make("acrobot", observation="state")
        obs, info = env.reset(seed=3)
        obs2, reward, terminated, truncated, info = env.step(env.action_space.sample())
        print(obs.shape, float(reward) <= 0.0)
        print(sorted(cdacn.metrics_columns())[:2])
    """)
    path, shape, _ = out.splitlines()[:3]
    site = pathlib.Path(path).resolve()
    assert str(site).startswith(str(venv.resolve())), f"cdacn imported from {site}, not the venv"
    assert "site-packages" in site.parts
    assert shape.startswith("(") and shape.endswith("True")


def test_the_installed_package_trains(installed, tmp_path):
    """The LibTorch module (_learn) loads and a tiny run trains, from the installed package."""
    venv, _ = installed
    out = run_python(venv, tmp_path, """
        import cdacn
        r = cdacn.train("quick", {"run.iterations": 40, "run.eval_every": 20,
                                  "run.eval_steps": 10, "agent.warmup": 16,
                                  "agent.batch_size": 8}, out="r")
        print(r.finished, len(cdacn.read_metrics(r.run_dir)))
    """)
    assert out.split()[-2:] == ["True", "3"]  # rows at iterations 0, 20 and 40


def test_the_command_is_installed(installed, tmp_path):
    venv, _ = installed
    done = subprocess.run([str(venv / "bin" / "cdacn"), "envs"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "acrobot" in done.stdout and "bounce" in done.stdout


def test_the_package_holds_its_modules(installed):
    venv, _ = installed
    site = next((venv / "lib").glob("python3*/site-packages/cdacn"))
    names = {p.name.split(".")[0] for p in site.iterdir()}
    assert {"__init__", "env", "learn", "spaces", "vector", "_envs", "_learn"} <= names
