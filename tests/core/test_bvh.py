# SPDX-License-Identifier: GPL-3.0-or-later
"""_marey.read_bvh against an independent pure-Python reader (the oracle below, written for this
test: line-based where the C reader is a byte cursor, Python's float() where the C reader has its
own number scanner) on the shared files, small edge cases, every error kind, and Hypothesis:
random skeletons and motions written out in random styles and parsed back exactly.

The shared files are ../shared/data/bvh beside the repository, or $MAREY_BVH_DIR (the tests that
need them are skipped, saying so, when the folder is absent).
"""
import gc
import os
import pathlib
import re

import pytest
from hypothesis import given, strategies as st

import _marey

from leakcheck import OBJECT_SLACK, RSS_GROWTH, rss

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CHANNEL_NAMES = ("Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation")


@pytest.fixture(scope="module")
def bvh_dir():
    path = os.environ.get("MAREY_BVH_DIR") or os.path.join(os.path.dirname(ROOT), "shared", "data", "bvh")
    if not os.path.isdir(path):
        pytest.skip(f"no BVH data at {path} (set MAREY_BVH_DIR or put ../shared/data/bvh beside the repo)")
    files = sorted(pathlib.Path(path).glob("*.bvh"))
    if not files:
        pytest.skip(f"no .bvh file in {path}")
    return files


# --- the oracle --------------------------------------------------------------------------------

def oracle_read(text):
    """A plain reader of the BVH files this test writes and of the shared files: one statement
    per line (the layout every exporter writes), names = rest of the line, float() for numbers.
    Returns the same fields as read_bvh, with lists for the buffers."""
    lines = re.split(r"\r\n|\r|\n", text.lstrip("\ufeff"))
    words = [ln.split() for ln in lines]
    i = 0

    def next_words():
        nonlocal i
        while not words[i]:
            i += 1
        i += 1
        return lines[i - 1], words[i - 1]

    line, w = next_words()
    assert w == ["HIERARCHY"] or w[0].upper() == "HIERARCHY"
    names, parents, offsets, channels, end_sites = [], [], [], [], []
    stack = []
    in_end = False
    while True:
        line, w = next_words()
        key = w[0].upper()
        if key in ("ROOT", "JOINT"):
            name = line.strip()[len(w[0]):].strip()
            if name.endswith("{") and (name == "{" or name[-2].isspace()):
                name = name[:-1].strip()
            parents.append(stack[-1] if stack else -1)
            names.append(name)
            stack.append(len(names) - 1)
            channels.append(())
        elif key == "END":
            in_end = True
        elif key == "OFFSET":
            xyz = [float(v) for v in w[1:4]]
            if in_end:
                end_sites.append((stack[-1], tuple(xyz)))
            else:
                offsets.extend(xyz)
        elif key == "CHANNELS":
            n = int(w[1])
            canon = {c.lower(): c for c in CHANNEL_NAMES}
            channels[-1] = tuple(canon[c.lower()] for c in w[2:2 + n])
        elif key == "}":
            if in_end:
                in_end = False
            else:
                stack.pop()
        elif key == "MOTION":
            break
    rest = " ".join(" ".join(x) for x in words[i:]).split()
    assert rest[0].lower() == "frames:"
    frames = int(rest[1])
    assert [r.lower() for r in rest[2:4]] == ["frame", "time:"]
    frame_time = float(rest[4])
    motion = [float(v) for v in rest[5:]]
    return dict(names=tuple(names), parents=tuple(parents), offsets=offsets,
                channels=tuple(channels), end_sites=tuple(end_sites), frame_time=frame_time,
                frames=frames, motion=motion, channel_count=sum(len(c) for c in channels))


def reader_lines(data):
    """Lines of a file as read_bvh counts them: 1 + the line ends (LF, CR LF, lone CR) that are
    not the file's last bytes (the "line" after a final newline is not a line)."""
    return 1 + sum(1 for m in re.finditer(rb"\r\n|\r|\n", data) if m.end() < len(data))


def as_plain(b):
    """read_bvh's result with the buffers as lists (for == against the oracle)."""
    return dict(names=b.names, parents=b.parents, offsets=list(b.offsets), channels=b.channels,
                end_sites=b.end_sites, frame_time=b.frame_time, frames=b.frames,
                motion=list(b.motion), channel_count=b.channel_count)


def assert_same(got, want):
    for key in want:
        assert got[key] == want[key], key


# --- the shared files ----------------------------------------------------------------------------

def test_shared_files_match_the_oracle(bvh_dir):
    for path in bvh_dir:
        data = path.read_bytes()
        want = oracle_read(data.decode("utf-8"))
        got = _marey.read_bvh(path)
        assert_same(as_plain(got), want)
        assert len(got.motion) == got.frames * got.channel_count
        assert got.motion.typecode == "d" and got.offsets.typecode == "d"
        # every way of giving the file gives the same result
        for src in (str(path), data, bytearray(data), memoryview(data)):
            assert as_plain(_marey.read_bvh(src)) == as_plain(got)


def test_shared_files_stated_sizes(bvh_dir):
    """What SOURCES.txt beside the files states (joints, channels, frames, End Sites)."""
    stated = {"bvhtoolbox_walk01.bvh": (19, 60, 101, 5), "cmu31_jumping_jacks.bvh": (31, 96, 125, 7),
              "fair1_dab.bvh": (27, 84, 339, 7), "rokoko_jesse_dance.bvh": (60, 183, 1007, 13)}
    for path in bvh_dir:
        if path.name in stated:
            b = _marey.read_bvh(path)
            assert (len(b.names), b.channel_count, b.frames, len(b.end_sites)) == stated[path.name]


# --- features and edge cases ------------------------------------------------------------------

SMALL = """HIERARCHY
ROOT Hips
{
  OFFSET 0 1.5e1 -2E-1
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 .5 5.
    CHANNELS 6 Yrotation Zposition Xrotation Xposition Zrotation Yposition
    End Site
    {
      OFFSET 0 1 0
    }
  }
  JOINT Left Leg
  {
    OFFSET 1 -1 0
    CHANNELS 3 Zrotation Xrotation Yrotation
  }
}
MOTION
Frames: 2
Frame Time: 0.04
1 2 3 4 5 6 7 8 9 10 11 12 13 14 15
-1e-3 2.5E+2 0 0 0 0 0 0 0 0 0 0 0 0 -0
"""


def test_small_file_fields():
    b = _marey.read_bvh(SMALL.encode())
    assert b.names == ("Hips", "Spine", "Left Leg")
    assert b.parents == (-1, 0, 0)
    assert list(b.offsets) == [0, 15, -0.2, 0, 0.5, 5, 1, -1, 0]
    assert b.channels[1] == ("Yrotation", "Zposition", "Xrotation", "Xposition", "Zrotation", "Yposition")
    assert b.end_sites == ((1, (0.0, 1.0, 0.0)),)
    assert (b.frames, b.frame_time, b.channel_count) == (2, 0.04, 15)
    assert list(b.motion[:15]) == list(range(1, 16)) and b.motion[15:17].tolist() == [-1e-3, 250.0]
    assert_same(as_plain(b), oracle_read(SMALL))


def restyle(text, style):
    """SMALL written another way: CR LF or CR line ends, tabs between words (not inside the name
    "Left Leg": a name may not hold a tab), or a byte order mark, blank lines and lower case."""
    if style == "crlf":
        return text.replace("\n", "\r\n")
    if style == "cr":
        return text.replace("\n", "\r")
    if style == "tabs":
        return "\n".join(ln.replace("  ", "\t") if ln.lstrip().startswith(("ROOT", "JOINT"))
                         else ln.replace("  ", "\t").replace(" ", "\t \t") for ln in text.split("\n"))
    return "\ufeff" + text.replace("\n", " \t\r\n\n").lower()


@pytest.mark.parametrize("style", ["crlf", "cr", "tabs", "mixed"])
def test_line_ends_and_whitespace_do_not_matter(style):
    b = _marey.read_bvh(restyle(SMALL, style).encode("utf-8"))
    want = as_plain(_marey.read_bvh(SMALL.encode()))
    if style == "mixed":  # lower-casing the keywords lower-cased the names too
        want["names"] = tuple(n.lower() for n in want["names"])
    assert as_plain(b) == want


def test_tab_inside_a_name_is_refused():
    with pytest.raises(ValueError, match=r"^read_bvh\(\): line 2: expected a joint name without control"):
        _marey.read_bvh(b"HIERARCHY\nROOT a\tb\n{\nOFFSET 0 0 0\n}\nMOTION\nFrames: 0\nFrame Time: 1\n")


def test_frames_zero_and_no_channels():
    b = _marey.read_bvh(b"HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n}\n"
                        b"MOTION\nFrames: 0\nFrame Time: 0.5\n")
    assert b.frames == 0 and len(b.motion) == 0 and b.channel_count == 3
    b = _marey.read_bvh(b"HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\n}\nMOTION\nFrames: 4\nFrame Time: 0.5")
    assert b.frames == 4 and len(b.motion) == 0 and b.channels == ((),)


def test_several_roots_and_braces_on_the_name_line():
    b = _marey.read_bvh(b"HIERARCHY\nROOT a {\nOFFSET 0 0 0\nCHANNELS 1 Zrotation\n}\n"
                        b"ROOT b\n{\nOFFSET 1 0 0\nJOINT c {\nOFFSET 0 0 0\nCHANNELS 2 Xposition Xrotation\n}\n}\n"
                        b"MOTION\nFrames: 1\nFrame Time: 1\n7 8 9\n")
    assert b.names == ("a", "b", "c") and b.parents == (-1, -1, 1) and list(b.motion) == [7, 8, 9]


def test_numbers_are_correctly_rounded():
    nums = ["0.1000000000000000055511151231257827", "123456789012345678901234567890", "9007199254740993",
            "4.9406564584124654e-324", "1e-400", "1.7976931348623157e308", "-.5e+1", "00012.5000", "+3"]
    text = ("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 1 Xposition\n}\nMOTION\n"
            f"Frames: {len(nums)}\nFrame Time: 1\n" + "\n".join(nums) + "\n")
    assert list(_marey.read_bvh(text.encode()).motion) == [float(s) for s in nums]


# --- errors ------------------------------------------------------------------------------------

HEAD = "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n}\n"
M2 = "MOTION\nFrames: 2\nFrame Time: 0.1\n"
ERRORS = [  # (text, line, words of the message)
    ("", 1, "expected HIERARCHY"),
    ("HIERARCHY\nROOT r\n{\nOFFSET 1 2\n", 4, "z of OFFSET, found end of file"),
    ("HIERARCHY\nROOT r\n{\nOFFSET 1 2 3\n", 4, "unexpected end of file: expected '}' closing joint 'r'"),
    (HEAD + M2, 9, "truncated motion: expected 2 frames"),
    (HEAD + M2 + "1 2 3\n", 10, "truncated motion"),
    (HEAD + M2 + "1 2 3\n4 5\n", 11, "channel count mismatch: expected 3 values on frame 2's line, found 2"),
    (HEAD + M2 + "1 2 3 4\n", 10, "channel count mismatch"),
    (HEAD + M2 + "1 2 3\n4 5 6\n7 8 9\n", 12, "end of the file after the 2 frames"),
    ("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 2 Xrotation Wrotation\n", 5, "channel 2 of 2"),
    ("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 2 Xrotation Xrotation\n", 5, "found Xrotation twice"),
    ("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nCHANNELS 8\n", 5, "at most 6 channels"),
    (HEAD + M2 + "1 2 3\n4 nan 6\n", 11, "finite number for value 2 of frame 2"),
    (HEAD + M2 + "1 2 3\n4 -1.#IND 6\n", 11, "finite number"),
    ("HIERARCHY\nROOT r\n{\nOFFSET 0 1e400 0\n", 4, "finite number for y of OFFSET"),
    (HEAD + "MOTION\nFrames: 2\nFrame Time: 0\n", 9, "frame time > 0, found '0'"),
    (HEAD + "MOTION\nFrames: 2\nFrame Time: -1\n", 9, "frame time > 0"),
    (HEAD + "MOTION\nFrames: two\nFrame Time: 1\n", 8, "whole number of frames"),
    (HEAD + "MOTION\nFrames: 99999999999999999999999\nFrame Time: 1\n", 8, "fits in memory"),
    ("HIERARCHY\nJOINT j\n", 2, "expected ROOT, found 'JOINT'"),
    ("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nMOTION\n", 5, "JOINT, End Site or '}' in joint 'r' of line 2"),
    (HEAD + "}\n", 7, "expected ROOT or MOTION, found '}'"),
    ("HIERARCHY\nROOT r\nOFFSET 0 0 0\n", 3, "'{' after ROOT 'r'"),
    ("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nEnd Site\n{\nOFFSET 0 0 0\n", 7, "'}' closing the End Site"),
    ("HIERARCHY\nROOT\n", 2, "a joint name after ROOT"),
    ("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\nJOINT r\n{\nOFFSET 0 0 0\n}\n}\nMOTION\nFrames: 0\nFrame Time: 1\n",
     5, "unique joint names, found 'r' again (first on line 2)"),
    ("HIERARCHY\r\nROOT r\r\n{\r\nOFFSET 0 0 x\r\n", 4, "z of OFFSET, found 'x'"),
]


@pytest.mark.parametrize("text,line,words", ERRORS, ids=[str(k) for k in range(len(ERRORS))])
def test_every_error_kind_is_a_value_error_naming_the_line(text, line, words):
    with pytest.raises(ValueError) as info:
        _marey.read_bvh(text.encode())
    msg = str(info.value)
    assert msg.startswith(f"read_bvh(): line {line}: "), msg
    assert words in msg, msg
    assert info.value.lineno == line


def test_invalid_utf8_name_is_a_value_error():
    with pytest.raises(ValueError, match=r"^read_bvh\(\): line 2: expected a UTF-8 joint name, found 'a\\xFF'"):
        _marey.read_bvh(b"HIERARCHY\nROOT a\xff\n{\n")


def test_argument_errors():
    for bad in (3, None, 2.5, ["HIERARCHY"]):
        with pytest.raises(TypeError, match=r"^read_bvh\(\): path_or_bytes must be a path"):
            _marey.read_bvh(bad)
    with pytest.raises(TypeError, match=r"^read_bvh\(\)"):
        _marey.read_bvh()
    with pytest.raises(TypeError, match=r"^read_bvh\(\): path_or_bytes must be a contiguous"):
        _marey.read_bvh(memoryview(b"HIERARCHY  ")[::2])
    with pytest.raises(FileNotFoundError):
        _marey.read_bvh(os.path.join(ROOT, "no-such-file.bvh"))
    # bytes are the content, never a path
    with pytest.raises(ValueError, match=r"^read_bvh\(\): line 1: expected HIERARCHY"):
        _marey.read_bvh(os.fsencode(os.path.join(ROOT, "README.md")))


@pytest.mark.parametrize("name", ["\ud800.bvh", "a\0b.bvh"])
def test_a_name_no_file_can_have_is_a_value_error_naming_the_function(name):
    # CPython's own UnicodeEncodeError / "embedded null byte" name no function (found by the
    # fuzz layer's sweep)
    with pytest.raises(ValueError, match=r"^read_bvh\(\): path is not a valid file name"):
        _marey.read_bvh(name)


def test_path_like_and_bytes_path_via_pathlike(tmp_path):
    p = tmp_path / "small.bvh"
    p.write_bytes(SMALL.encode())

    class BytesPath:
        def __fspath__(self):
            return os.fsencode(str(p))

    want = as_plain(_marey.read_bvh(SMALL.encode()))
    assert as_plain(_marey.read_bvh(p)) == want
    assert as_plain(_marey.read_bvh(BytesPath())) == want


def test_path_read_as_mapped_as_piped_equals_bytes(tmp_path):
    # the three ways a path is read (csrc/py/bvh.c read_path): a small file read, a large one
    # (>= 64 kB) mapped, a FIFO (no size) read to its end; each gives what its bytes give
    big = (HEAD + f"MOTION\nFrames: 9000\nFrame Time: 0.1\n" + "1.5 -2.25 3\n" * 9000).encode()
    assert len(big) > 64 * 1024
    for text in (SMALL.encode(), big):
        p = tmp_path / "f.bvh"
        p.write_bytes(text)
        assert as_plain(_marey.read_bvh(str(p))) == as_plain(_marey.read_bvh(text))
    if not hasattr(os, "mkfifo"):
        return
    fifo = str(tmp_path / "pipe.bvh")
    os.mkfifo(fifo)
    import threading

    def feed():
        with open(fifo, "wb") as f:
            f.write(big)
    writer = threading.Thread(target=feed)
    writer.start()
    try:
        got = _marey.read_bvh(fifo)
    finally:
        writer.join()
    assert as_plain(got) == as_plain(_marey.read_bvh(big))


def test_a_directory_is_the_oserror_io_open_raises(tmp_path):
    with pytest.raises(IsADirectoryError) as info:
        _marey.read_bvh(str(tmp_path))
    assert info.value.filename == str(tmp_path)
    with pytest.raises(IsADirectoryError):
        _marey.read_bvh(tmp_path)
    with pytest.raises(FileNotFoundError) as info:
        _marey.read_bvh(str(tmp_path / "missing.bvh"))
    assert info.value.filename == str(tmp_path / "missing.bvh")


def test_gil_is_released_while_parsing(gil_ticks):
    frame = " ".join(["-123.4567"] * 60) + "\n"
    text = ("HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\n" + "".join(
        f"JOINT j{k}\n{{\nOFFSET 0 0 0\nCHANNELS 6 Xposition Yposition Zposition Xrotation Yrotation Zrotation\n}}\n"
        for k in range(10)) + "}\nMOTION\nFrames: 20000\nFrame Time: 0.01\n" + frame * 20000).encode()
    assert max(gil_ticks(lambda: _marey.read_bvh(text))) > 0


def test_no_leak_on_success_and_error_paths():
    good = SMALL.encode()
    bad = (HEAD + M2 + "1 2 3\n4 5\n").encode()

    def once():
        _marey.read_bvh(good)
        try:
            _marey.read_bvh(bad)
        except ValueError:
            pass

    for _ in range(200):
        once()
    gc.collect()
    objects, mem = len(gc.get_objects()), rss()
    for _ in range(3000):
        once()
    gc.collect()
    assert len(gc.get_objects()) - objects < OBJECT_SLACK
    assert rss() - mem < RSS_GROWTH


# --- Hypothesis: random skeletons written out and read back -----------------------------------

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
name_chars = st.characters(whitelist_categories=("Lu", "Ll", "Nd"), whitelist_characters="_:.-é")


@st.composite
def skeletons(draw):
    """A random tree (parents in DFS order: the order a file lists joints), channels, offsets, End
    Sites, motion, and a writing style."""
    n = draw(st.integers(1, 10))
    children = {-1: []}
    for j in range(n):
        parent = -1 if j == 0 else draw(st.sampled_from(list(range(j))))
        children.setdefault(parent, []).append(j)
        children.setdefault(j, [])
    order, parents = [], {}
    todo = [(-1, c) for c in reversed(children[-1])]
    while todo:  # preorder: the renumbering the file's order implies
        p, j = todo.pop()
        parents[j] = p
        order.append(j)
        todo.extend((j, c) for c in reversed(children[j]))
    names = draw(st.lists(st.text(name_chars, min_size=1, max_size=8), min_size=n, max_size=n, unique=True))
    chans = [tuple(draw(st.permutations(CHANNEL_NAMES))[:draw(st.integers(0, 6))]) for _ in range(n)]
    offsets = [draw(st.tuples(finite, finite, finite)) for _ in range(n)]
    ends = {j: draw(st.tuples(finite, finite, finite)) for j in range(n) if not children[j] and draw(st.booleans())}
    frames = draw(st.integers(0, 4))
    total = sum(len(c) for c in chans)
    motion = draw(st.lists(finite, min_size=frames * total, max_size=frames * total))
    style = dict(eol=draw(st.sampled_from(["\n", "\r\n", "\r"])), sep=draw(st.sampled_from([" ", "\t", " \t "])),
                 indent=draw(st.sampled_from(["", "\t", "  "])), upper=draw(st.booleans()),
                 exp=draw(st.booleans()))
    return n, children, order, parents, names, chans, offsets, ends, frames, motion, style


def write_bvh(n, children, order, parents, names, chans, offsets, ends, frames, motion, style):
    eol, sep, ind = style["eol"], style["sep"], style["indent"]
    kw = (lambda s: s.upper()) if style["upper"] else (lambda s: s.lower())

    def num(x):
        return f"{x:.17e}" if style["exp"] else repr(x)

    out = [kw("HIERARCHY")]

    def joint(j, depth):
        pad = ind * depth
        out.append(pad + kw("ROOT" if parents[j] < 0 else "JOINT") + " " + names[j])
        out.append(pad + "{")
        out.append(pad + ind + kw("OFFSET") + sep + sep.join(num(v) for v in offsets[j]))
        out.append(pad + ind + kw("CHANNELS") + sep + str(len(chans[j])) + "".join(sep + c for c in chans[j]))
        for c in children[j]:
            joint(c, depth + 1)
        if j in ends:
            out.append(pad + ind + "End Site" + eol + pad + ind + "{")
            out.append(pad + ind * 2 + kw("OFFSET") + sep + sep.join(num(v) for v in ends[j]))
            out.append(pad + ind + "}")
        out.append(pad + "}")

    for r in children[-1]:
        joint(r, 0)
    out += [kw("MOTION"), "Frames:" + sep + str(frames), "Frame Time:" + sep + "0.0333"]
    file_chan = [c for j in order for c in chans[j]]  # columns as the file lists them
    width = len(file_chan)
    # motion was drawn per joint in index order; the file's columns are in preorder
    cols, at = {}, 0
    for j in range(n):
        cols[j] = list(range(at, at + len(chans[j])))
        at += len(chans[j])
    perm = [c for j in order for c in cols[j]]
    rows = [[motion[f * width + c] for c in perm] for f in range(frames)]
    out += [sep.join(num(v) for v in row) for row in rows if row]
    return eol.join(out) + eol, rows


@given(skeletons())
def test_random_skeletons_round_trip_exactly(sk):
    n, children, order, parents, names, chans, offsets, ends, frames, motion, style = sk
    text, rows = write_bvh(*sk)
    b = _marey.read_bvh(text.encode("utf-8"))
    index = {j: k for k, j in enumerate(order)}
    assert b.names == tuple(names[j] for j in order)
    assert b.parents == tuple(index[parents[j]] if parents[j] >= 0 else -1 for j in order)
    assert list(b.offsets) == [v for j in order for v in offsets[j]]
    assert b.channels == tuple(chans[j] for j in order)
    assert b.end_sites == tuple((index[j], ends[j]) for j in order if j in ends)
    assert b.frames == frames and b.frame_time == 0.0333
    width = sum(len(c) for c in chans)
    assert list(b.motion) == ([v for row in rows for v in row] if width else [])
    assert_same(as_plain(b), oracle_read(text))


@given(st.binary(min_size=0, max_size=6), st.integers(0, len(SMALL) - 1), st.integers(0, 6))
def test_random_corruptions_give_a_result_or_a_value_error(junk, at, cut):
    data = bytearray(SMALL.encode())
    data[at:at + cut] = junk
    try:
        b = _marey.read_bvh(bytes(data))
    except ValueError as e:
        lines = reader_lines(bytes(data))
        assert str(e).startswith("read_bvh(): line ") and 1 <= e.lineno <= lines, (str(e), lines)
    else:
        assert len(b.motion) == b.frames * b.channel_count and len(b.offsets) == 3 * len(b.names)
