#!/usr/bin/env python3
"""Checks a built rptrack wheel (and sdist) before it is published: platform tag and glibc symbol versions.

A wheel tagged manylinux2014 promises to load on glibc 2.17 and later, but the tag is only what the
builder wrote into the file name: the extension module itself names the glibc symbol versions it links
against (its ELF ``.gnu.version_r`` section), and one ``GLIBC_2.34`` symbol is enough for ``import`` to fail
on Ubuntu 20.04 (glibc 2.31). This script reads those versions from every shared object in the wheel,
without objdump or auditwheel (neither is needed where the wheel is checked), and fails when the newest is
newer than the tag allows or the tag is not a manylinux one. For an sdist it checks that the files a
source build needs are in it.

    python3 scripts/check_wheel.py dist/rptrack-*.whl [dist/rptrack-*.tar.gz] [--max-glibc 2.17]

Prints one line per file (its tag and newest glibc version); exits 1 with a one-line reason otherwise.
"""

from __future__ import annotations

import argparse
import re
import struct
import sys
import tarfile
import zipfile
from pathlib import Path

SHT_GNU_VERNEED = 0x6FFFFFFE
# What a source build of the sdist reads: the crate, its lock file, the binding module and the package.
SDIST_NEEDS = ("pyproject.toml", "Cargo.toml", "Cargo.lock", "rust/lib.rs", "python/rptrack/__init__.py",
               "python/rptrack/cli.py")


def needed_versions(elf: bytes) -> dict[str, set[str]]:
    """The symbol versions an ELF file needs, per library (``{"libc.so.6": {"GLIBC_2.14", ...}}``), read
    from its SHT_GNU_verneed section (Elf64/Elf32, either byte order)."""
    if elf[:4] != b"\x7fELF":
        raise ValueError("not an ELF file")
    is64 = elf[4] == 2
    end = "<" if elf[5] == 1 else ">"
    if is64:
        shoff, = struct.unpack_from(end + "Q", elf, 0x28)
        shentsize, shnum = struct.unpack_from(end + "HH", elf, 0x3A)
        sh_fmt = end + "IIQQQQIIQQ"
    else:
        shoff, = struct.unpack_from(end + "I", elf, 0x20)
        shentsize, shnum = struct.unpack_from(end + "HH", elf, 0x2E)
        sh_fmt = end + "IIIIIIIIII"
    sections = [struct.unpack_from(sh_fmt, elf, shoff + i * shentsize) for i in range(shnum)]
    out: dict[str, set[str]] = {}
    for _name, sh_type, _flags, _addr, offset, _size, link, info, _align, _entsize in sections:
        if sh_type != SHT_GNU_VERNEED:
            continue
        strtab = sections[link][4]  # the linked string table's file offset

        def string(at: int, base: int = strtab) -> str:
            stop = elf.index(b"\0", base + at)
            return elf[base + at:stop].decode("ascii", "replace")

        pos = offset
        for _ in range(info):  # info: the number of Verneed entries
            _version, cnt, file_, aux, next_ = struct.unpack_from(end + "HHIII", elf, pos)
            names = out.setdefault(string(file_), set())
            apos = pos + aux
            for _ in range(cnt):
                _hash, _flags2, _other, name, anext = struct.unpack_from(end + "IHHII", elf, apos)
                names.add(string(name))
                apos += anext
            if not next_:
                break
            pos += next_
    return out


def glibc_version(names) -> tuple[int, ...]:
    """The newest ``GLIBC_x.y[.z]`` among ``names`` as a tuple ((0,) when there is none)."""
    found = [tuple(int(p) for p in m.group(1).split(".")) for n in names if (m := re.fullmatch(r"GLIBC_([\d.]+)", n))]
    return max(found, default=(0,))


def wheel_tags(name: str) -> list[str]:
    """The platform tags in a wheel's file name (``...-cp310-abi3-manylinux2014_x86_64.manylinux_2_17_x86_64``)."""
    stem = name[: -len(".whl")] if name.endswith(".whl") else name
    return stem.split("-")[-1].split(".")


def tag_glibc(tag: str) -> tuple[int, ...] | None:
    """The glibc a manylinux tag promises: manylinux2014 -> 2.17, manylinux_2_28 -> 2.28; None otherwise."""
    legacy = {"manylinux1": (2, 5), "manylinux2010": (2, 12), "manylinux2014": (2, 17)}
    if m := re.match(r"(manylinux\d+)_", tag):
        return legacy.get(m.group(1))
    if m := re.match(r"manylinux_(\d+)_(\d+)_", tag):
        return int(m.group(1)), int(m.group(2))
    return None


def check_wheel(path: Path, max_glibc: tuple[int, ...]) -> str:
    tags = wheel_tags(path.name)
    promised = [g for g in map(tag_glibc, tags) if g is not None]
    if not promised:
        raise SystemExit(f"{path.name}: platform tag {'.'.join(tags)} is not a manylinux tag (PyPI refuses "
                         "linux_x86_64 wheels)")
    newest_tag = max(promised)
    if newest_tag > max_glibc:
        raise SystemExit(f"{path.name}: tagged for glibc {fmt(newest_tag)}, newer than the {fmt(max_glibc)} asked for")
    newest = (0,)
    with zipfile.ZipFile(path) as zf:
        objects = [n for n in zf.namelist() if n.endswith(".so") or ".so." in n]
        if not objects:
            raise SystemExit(f"{path.name}: no extension module (.so) in the wheel")
        for n in objects:
            libs = needed_versions(zf.read(n))
            newest = max(newest, glibc_version(set().union(*libs.values()) if libs else set()))
    if newest > min(promised):
        raise SystemExit(f"{path.name}: needs glibc {fmt(newest)} symbols but is tagged for glibc {fmt(min(promised))}"
                         " (built against the build machine's glibc: use maturin --zig --compatibility manylinux2014)")
    return f"{path.name}: tags {'.'.join(tags)}; newest glibc symbol version GLIBC_{fmt(newest)} (<= {fmt(max_glibc)})"


def check_sdist(path: Path) -> str:
    with tarfile.open(path) as tf:
        names = {n.split("/", 1)[1] for n in tf.getnames() if "/" in n}
    missing = [n for n in SDIST_NEEDS if n not in names]
    if missing:
        raise SystemExit(f"{path.name}: the sdist lacks {', '.join(missing)}")
    return f"{path.name}: sdist with {len(names)} files, including {', '.join(SDIST_NEEDS)}"


def fmt(version: tuple[int, ...]) -> str:
    return ".".join(map(str, version))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="+", type=Path, help="wheels (.whl) and sdists (.tar.gz)")
    ap.add_argument("--max-glibc", default="2.17", help="newest glibc the wheel may need (default 2.17)")
    args = ap.parse_args(argv)
    limit = tuple(int(p) for p in args.max_glibc.split("."))
    for f in args.files:
        if not f.is_file():
            raise SystemExit(f"{f}: no such file")
        print(check_wheel(f, limit) if f.suffix == ".whl" else check_sdist(f))
    return 0


if __name__ == "__main__":
    sys.exit(main())
