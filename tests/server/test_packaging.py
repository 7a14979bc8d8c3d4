"""The page ships in the wheel (a non-editable install must serve it too)."""

import fnmatch
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_every_page_file_is_in_the_wheel_data_files():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())
    patterns = cfg["tool"]["setuptools"]["data-files"]["share/hpfviz/web"]
    files = sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / "web").iterdir()
                   if p.is_file() and not p.name.startswith("."))
    assert files and "web/index.html" in files
    missing = [f for f in files if not any(fnmatch.fnmatch(f, pat) for pat in patterns)]
    assert not missing, f"add to [tool.setuptools.data-files]: {missing}"


def test_web_dir_is_found_in_a_checkout_and_in_an_installed_prefix(tmp_path, monkeypatch):
    from hpfviz.server import settings

    assert settings._default_web_dir() == ROOT / "web"
    # an installed copy under <prefix>/share/hpfviz/web, no checkout beside the package
    installed = tmp_path / "share" / "hpfviz" / "web"
    installed.mkdir(parents=True)
    (installed / "index.html").write_text("<!doctype html>")
    fake_pkg = tmp_path / "site" / "hpfviz" / "server" / "settings.py"
    monkeypatch.setattr(settings, "__file__", str(fake_pkg))
    monkeypatch.setattr(settings.sys, "prefix", str(tmp_path))
    assert settings._default_web_dir() == installed
