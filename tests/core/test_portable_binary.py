# SPDX-License-Identifier: GPL-3.0-or-later
"""The Linux x86-64 module loads on glibc 2.28 (manylinux_2_28, Blender's own builds' floor).

A shared object names, per undefined symbol, the symbol version it needs (``exp@GLIBC_2.29``);
the dynamic loader refuses to load it where glibc lacks one of those versions. So the newest
GLIBC_ version the module needs is its glibc floor. The versions are read twice: from the ELF
file itself (the .gnu.version_r "version needed" section, parsed here from the ELF spec), and,
where binutils is installed, with ``objdump -T`` (an oracle nobody here wrote); both must agree.
csrc/platform/glibc_2_28.h is the fix when this fails.
"""
import glob
import os
import re
import shutil
import struct
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
# manylinux_2_28: the glibc of RHEL/Rocky 8, and what Blender's Linux builds require.
GLIBC_FLOOR = (2, 28)
SHT_DYNSYM, SHT_GNU_VERSYM, SHT_GNU_VERNEED = 11, 0x6FFFFFFF, 0x6FFFFFFE

pytestmark = pytest.mark.skipif(not (sys.platform.startswith("linux")), reason="ELF/glibc: Linux only")


def module_path():
    found = glob.glob(os.path.join(REPO, "addon", "_marey*.so"))
    assert len(found) == 1, "expected one built addon/_marey*.so, found %s" % found
    return found[0]


def needed_versions(path):
    """{symbol: version} for every undefined symbol bound to a needed version (ELF64 LE)."""
    with open(path, "rb") as fh:
        data = fh.read()
    assert data[:4] == b"\x7fELF" and data[4] == 2 and data[5] == 1, "not a little-endian ELF64 file"
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize) for i in range(shnum)]

    def strings(index):
        return data[sections[index][4]:sections[index][4] + sections[index][5]]

    def cstr(table, off):
        return table[off:table.index(b"\0", off)].decode()

    # version index -> name, from the verneed entries and their aux records
    names = {}
    for sec in sections:
        if sec[1] != SHT_GNU_VERNEED:
            continue
        table, off = strings(sec[6]), sec[4]
        for _ in range(sec[7]):
            _ver, cnt, _file, aux, nxt = struct.unpack_from("<HHIII", data, off)
            a = off + aux
            for _ in range(cnt):
                _hash, _flags, other, name, anext = struct.unpack_from("<IHHII", data, a)
                names[other] = cstr(table, name)
                a += anext
            off += nxt
    dynsym = next(s for s in sections if s[1] == SHT_DYNSYM)
    versym = next(s for s in sections if s[1] == SHT_GNU_VERSYM)
    table = strings(dynsym[6])
    out = {}
    for i in range(dynsym[5] // 24):
        st_name, _info, _other, shndx = struct.unpack_from("<IBBH", data, dynsym[4] + 24 * i)
        ver, = struct.unpack_from("<H", data, versym[4] + 2 * i)
        ver &= 0x7FFF  # bit 15: hidden
        if shndx == 0 and ver in names:  # undefined, bound to a needed version
            out[cstr(table, st_name)] = names[ver]
    return out


def glibc_version(name):
    m = re.fullmatch(r"GLIBC_(\d+)\.(\d+)(?:\.(\d+))?", name)
    return tuple(int(x) for x in m.groups() if x is not None) if m else None


def test_module_needs_no_glibc_newer_than_2_28():
    needed = needed_versions(module_path())
    assert needed, "no versioned symbols read: the reader is broken"
    assert any(glibc_version(v) for v in needed.values())
    too_new = sorted("%s@%s" % (s, v) for s, v in needed.items()
                     if glibc_version(v) and glibc_version(v)[:2] > GLIBC_FLOOR)
    assert not too_new, ("_marey needs glibc symbols newer than %d.%d (add them to "
                         "csrc/platform/glibc_2_28.h): %s" % (GLIBC_FLOOR + (", ".join(too_new),)))


@pytest.mark.skipif(shutil.which("objdump") is None, reason="binutils (objdump) not installed")
def test_objdump_reads_the_same_symbol_versions():
    out = subprocess.run(["objdump", "-T", module_path()], stdout=subprocess.PIPE, text=True,
                         check=True).stdout
    # "0000000000000000      DF *UND*  0000000000000000 (GLIBC_2.2.5) exp"
    theirs = {m.group(2): m.group(1) for m in re.finditer(r"\*UND\*\s+\S+\s+\(?(GLIBC_[\d.]+)\)?\s+(\S+)", out)}
    ours = {s: v for s, v in needed_versions(module_path()).items() if v.startswith("GLIBC_")}
    assert theirs == ours


def test_the_reader_sees_a_symbol_newer_than_the_floor(tmp_path):
    """The check can fail: a library calling exp built WITHOUT the compat header needs
    exp@GLIBC_2.29 on this glibc (2.29+), and the reader must report it."""
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    libc = os.confstr("CS_GNU_LIBC_VERSION") or ""
    if glibc_version("GLIBC_" + libc.split()[-1])[:2] < (2, 29):
        pytest.skip("this glibc (%s) has no GLIBC_2.29 exp to catch" % libc)
    src = tmp_path / "e.c"
    src.write_text("#include <math.h>\ndouble f(double x) { return exp(x) + log(x); }\n")
    lib = tmp_path / "libe.so"
    subprocess.run([cc, "-O2", "-shared", "-fPIC", str(src), "-o", str(lib), "-lm"], check=True)
    assert needed_versions(str(lib))["exp"] == "GLIBC_2.29"
    fixed = tmp_path / "libf.so"
    subprocess.run([cc, "-O2", "-shared", "-fPIC", "-include",
                    os.path.join(REPO, "csrc", "platform", "glibc_2_28.h"), str(src), "-o", str(fixed), "-lm"],
                   check=True)
    assert needed_versions(str(fixed))["exp"] == "GLIBC_2.2.5"
    assert needed_versions(str(fixed))["log"] == "GLIBC_2.2.5"
