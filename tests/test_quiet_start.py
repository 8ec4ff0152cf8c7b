"""No Taichi banner on stdout or stderr for any command; --help never loads Taichi."""

import subprocess
import sys

import pytest

CLI = [sys.executable, "-m", "taichi_fish.running.cli"]


def _run(args, **kw):
    return subprocess.run(CLI + args, capture_output=True, text=True, timeout=120, **kw)


@pytest.mark.parametrize("args", [["--help"], ["run", "--help"], ["--version"], ["config", "--defaults"]])
def test_no_banner_without_work(args):
    r = _run(args)
    assert r.returncode == 0, r.stderr
    assert "[Taichi]" not in r.stdout + r.stderr


def test_help_does_not_import_taichi():
    code = ("import sys\nfrom taichi_fish.running.cli import main\n"
            "try:\n    main(['run', '--help'])\nexcept SystemExit:\n    pass\n"
            "print('TAICHI LOADED' if 'taichi' in sys.modules else 'no taichi')")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.stdout.strip().endswith("no taichi"), r.stdout + r.stderr


def test_a_run_prints_no_banner_and_version_names_taichi(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[run]\nt_end = 0.01\n[output]\nsnapshot_every = 0\n")
    r = _run(["run", str(cfg), "--out", str(tmp_path / "o"), "--quiet", "--no-plot"])
    assert r.returncode == 0, r.stderr
    # (stderr may hold a Taichi warning, e.g. its kernel cache locked by a parallel run)
    assert "[Taichi]" not in r.stdout + r.stderr and "version" not in r.stderr
    assert r.stdout.startswith("complete:")
    v = _run(["--version"]).stdout
    assert "taichi-fish" in v and "taichi 1." in v


def test_a_stale_offline_cache_lock_is_cleared(tmp_path) -> None:
    """A ticache.lock left by a killed process must not switch Taichi's offline cache off."""
    import os
    import subprocess
    import sys
    import time

    cache = tmp_path / "ticache"
    cache.mkdir()
    lock = cache / "ticache.lock"
    lock.touch()
    old = time.time() - 3600
    os.utime(lock, (old, old))
    code = ("from taichi_fish.base import backend; backend.init('cpu');"
            "from taichi_fish import summation; import numpy as np;"
            "z = np.array([1+1j, 2-1j]); summation.cauchy_sum(z, z, z, 'direct')")
    env = dict(os.environ, TI_OFFLINE_CACHE_FILE_PATH=str(cache))
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "Lock" not in r.stderr
    assert list(cache.glob("*.tic")), "the kernel was not written to the offline cache"
