"""Finding libepithelium and refusing a library of another C ABI version."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import epithelium as epi
from epithelium import _lib
from conftest import REPO


def test_loaded_library_is_this_repositorys_unless_chosen():
    p = epi.library_path()
    if os.environ.get(epi.LIB_ENV):
        assert p == Path(os.environ[epi.LIB_ENV])
    else:
        assert p.resolve() in {
            (REPO / "target" / prof / "libepithelium.so").resolve() for prof in ("release", "debug")
        } or p.resolve().parent == Path(epi.__file__).resolve().parent


def fake_tree(tmp_path):
    repo = tmp_path / "repo"
    pkg = repo / "target" / "pyenv" / "lib" / "site-packages" / "epithelium"
    pkg.mkdir(parents=True)
    (repo / "Cargo.toml").write_text("[package]\n")
    return repo, pkg


def put(path):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"not really a library")
    return path


def test_search_order(tmp_path):
    repo, pkg = fake_tree(tmp_path)
    with pytest.raises(epi.LibraryError) as info:
        epi.find_library({}, pkg)
    msg = str(info.value)
    assert "EPITHELIUM_LIB is not set" in msg and "cargo build --release" in msg
    assert str(repo / "target" / "release" / "libepithelium.so") in msg
    debug = put(repo / "target" / "debug" / "libepithelium.so")
    assert epi.find_library({}, pkg) == debug
    release = put(repo / "target" / "release" / "libepithelium.so")
    assert epi.find_library({}, pkg) == release
    beside = put(pkg / "libepithelium.so")
    assert epi.find_library({}, pkg) == beside
    chosen = put(tmp_path / "elsewhere" / "libepithelium.so")
    assert epi.find_library({"EPITHELIUM_LIB": str(chosen)}, pkg) == chosen
    assert epi.find_library({"EPITHELIUM_LIB": ""}, pkg) == beside  # empty means unset


def test_missing_explicit_library_is_refused(tmp_path):
    with pytest.raises(epi.LibraryError, match="EPITHELIUM_LIB = .*nope.so.* is not a file"):
        epi.find_library({"EPITHELIUM_LIB": str(tmp_path / "nope.so")}, tmp_path)


def test_abi_mismatch_is_refused():
    with pytest.raises(epi.LibraryError) as info:
        _lib.load(epi.library_path(), expected_abi=2)
    msg = str(info.value)
    assert "C ABI version 1" in msg and "written for version 2" in msg and "refusing" in msg


def test_not_a_library_is_refused(tmp_path):
    with pytest.raises(epi.LibraryError, match="cannot load"):
        _lib.load(put(tmp_path / "libepithelium.so"))


def run_python(code, **env):
    e = dict(os.environ)
    e.update(env)
    return subprocess.run([sys.executable, "-c", code], env=e, capture_output=True, text=True, timeout=60)


@pytest.mark.skipif(shutil.which("cc") is None, reason="needs a C compiler to build a fake library")
def test_a_library_of_another_abi_version_is_refused_at_first_use(tmp_path):
    src = tmp_path / "fake.c"
    src.write_text("unsigned epi_abi_version(void) { return 2; }\n")
    so = tmp_path / "libepithelium.so"
    subprocess.run(["cc", "-shared", "-fPIC", "-o", str(so), str(src)], check=True)
    r = run_python(
        "import epithelium as e\n"
        "try:\n"
        "    e.Tissue.lattice(8, 10, 2, 1)\n"
        "except e.LibraryError as x:\n"
        "    print('REFUSED', x)\n",
        EPITHELIUM_LIB=str(so),
    )
    assert r.returncode == 0, r.stderr
    assert "REFUSED" in r.stdout and "C ABI version 2" in r.stdout and "written for version 1" in r.stdout, r.stdout


def test_explicit_library_is_used():
    r = run_python(
        "import epithelium as e; t = e.Tissue.lattice(8, 10, 2, 1); print(e.library_path(), len(t))",
        EPITHELIUM_LIB=str(epi.library_path()),
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == [str(epi.library_path()), "320"]
