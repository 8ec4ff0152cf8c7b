"""Issue 13.5: no Taichi banner on stdout or stderr for any command; --help never loads Taichi."""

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
