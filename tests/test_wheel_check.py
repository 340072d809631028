"""scripts/check_wheel.py, which CI runs on every wheel it builds: the glibc symbol versions read from an
extension module's ELF file (checked against objdump and against a library compiled here), and the
wheel's platform tag held against them."""

from __future__ import annotations

import importlib.util
import io
import re
import shutil
import subprocess
import tarfile
import zipfile
from pathlib import Path

import pytest
import rptrack._core

SCRIPT = Path(__file__).parents[1] / "scripts" / "check_wheel.py"


@pytest.fixture(scope="module")
def cw():
    spec = importlib.util.spec_from_file_location("check_wheel", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def objdump_versions(path: Path) -> dict[str, set[str]]:
    out = subprocess.run(["objdump", "-p", str(path)], capture_output=True, text=True, check=True).stdout
    refs, lib = {}, None
    for line in out.split("Version References:", 1)[1].splitlines():
        if m := re.match(r"\s+required from (\S+):", line):
            lib = m.group(1)
            refs[lib] = set()
        elif lib and (m := re.match(r"\s+0x[0-9a-f]+ 0x[0-9a-f]+ \d+ (\S+)", line)):
            refs[lib].add(m.group(1))
        elif line.strip() and not line.startswith(" "):
            break
    return refs


def wheel_with(tmp_path: Path, so: Path, tag: str) -> Path:
    whl = tmp_path / f"rptrack-0.1.0-cp310-abi3-{tag}.whl"
    with zipfile.ZipFile(whl, "w") as zf:
        zf.write(so, "rptrack/_core.abi3.so")
        zf.writestr("rptrack/__init__.py", "")
    return whl


def test_the_extension_needs_the_versions_objdump_lists(cw):
    if shutil.which("objdump") is None:
        pytest.skip("objdump (binutils) is not installed")
    so = Path(rptrack._core.__file__)
    assert cw.needed_versions(so.read_bytes()) == objdump_versions(so)


def test_a_library_linked_against_newer_glibc_fails_the_manylinux2014_tag(cw, tmp_path):
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    src = tmp_path / "new.c"
    # reallocarray appeared in glibc 2.26: a library calling it cannot load on glibc 2.17.
    src.write_text("#include <stdlib.h>\nvoid *grow(void *p, size_t n) { return reallocarray(p, n, 8); }\n")
    so = tmp_path / "libnew.so"
    subprocess.run(["gcc", "-shared", "-fPIC", "-O1", "-o", str(so), str(src)], check=True, capture_output=True)
    needs = cw.needed_versions(so.read_bytes())
    assert "GLIBC_2.26" in needs["libc.so.6"] and cw.glibc_version(needs["libc.so.6"]) >= (2, 26)
    with pytest.raises(SystemExit, match=r"needs glibc 2\.\d+ symbols but is tagged for glibc 2\.17"):
        cw.check_wheel(wheel_with(tmp_path, so, "manylinux2014_x86_64.manylinux_2_17_x86_64"), (2, 17))
    # Tagged honestly it passes its own tag, and fails a limit older than the tag.
    honest = wheel_with(tmp_path, so, "manylinux_2_28_x86_64")
    assert "newest glibc symbol version GLIBC_2." in cw.check_wheel(honest, (2, 28))
    with pytest.raises(SystemExit, match="tagged for glibc 2.28, newer than the 2.17"):
        cw.check_wheel(honest, (2, 17))


def test_the_installed_extension_against_the_manylinux2014_promise(cw, tmp_path):
    """The extension this suite imports: from the zig-built wheel in CI (it must pass), from a plain source
    build on a developer's machine (glibc 2.36 here: it must fail, naming the version)."""
    so = Path(rptrack._core.__file__)
    libs = cw.needed_versions(so.read_bytes())
    newest = cw.glibc_version(set().union(*libs.values()))
    whl = wheel_with(tmp_path, so, "manylinux2014_x86_64.manylinux_2_17_x86_64")
    if newest <= (2, 17):
        assert f"GLIBC_{cw.fmt(newest)} (<= 2.17)" in cw.check_wheel(whl, (2, 17))
    else:
        with pytest.raises(SystemExit, match=f"needs glibc {re.escape(cw.fmt(newest))} symbols"):
            cw.check_wheel(whl, (2, 17))


def test_tags_and_sdists(cw, tmp_path):
    assert cw.tag_glibc("manylinux2014_x86_64") == (2, 17)
    assert cw.tag_glibc("manylinux_2_28_aarch64") == (2, 28)
    assert cw.tag_glibc("manylinux1_x86_64") == (2, 5)
    assert cw.tag_glibc("linux_x86_64") is None and cw.tag_glibc("musllinux_1_2_x86_64") is None
    assert cw.wheel_tags("rptrack-0.1.0-cp310-abi3-manylinux2014_x86_64.manylinux_2_17_x86_64.whl") == [
        "manylinux2014_x86_64", "manylinux_2_17_x86_64"]
    plain = wheel_with(tmp_path, Path(rptrack._core.__file__), "linux_x86_64")
    with pytest.raises(SystemExit, match="not a manylinux tag"):
        cw.check_wheel(plain, (2, 17))

    def sdist(names) -> Path:
        path = tmp_path / f"rptrack-{len(names)}.tar.gz"
        with tarfile.open(path, "w:gz") as tf:
            for n in names:
                info = tarfile.TarInfo(f"rptrack-0.1.0/{n}")
                info.size = 1
                tf.addfile(info, io.BytesIO(b"x"))
        return path

    assert "including pyproject.toml" in cw.check_sdist(sdist(cw.SDIST_NEEDS))
    with pytest.raises(SystemExit, match="lacks Cargo.lock, rust/lib.rs"):
        cw.check_sdist(sdist([n for n in cw.SDIST_NEEDS if n not in ("Cargo.lock", "rust/lib.rs")]))
