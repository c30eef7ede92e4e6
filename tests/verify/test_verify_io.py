"""Container-scan I/O: exact round trips of both forms and the labels, precise errors, --skip-bad."""

from __future__ import annotations

import numpy as np
import pytest

from graspkit.io.container_scans import (ContainerScan, PickLabel, ReadReport, format_pick_labels,
                                         format_scan_file, format_state_table, parse_pick_labels, parse_scan_file,
                                         parse_state_table, read_scan_dir, read_scans, write_scan_file)
from graspkit.io.errors import DataFormatError


def make_scan(seq=85, n_rows=4, per_point=False, rng=None, extra=None) -> ContainerScan:
    rng = rng or np.random.default_rng(seq)
    yaws = np.arange(109.0, 29.0, -1.0)[:10]
    d = np.round(rng.uniform(80, 8000, (n_rows, yaws.size)), 1)
    d[0, 0], d[1, 2] = 8191.0, 0.0  # no returns
    base = -9.992795 + 0.4713 * np.arange(n_rows)
    pitches = np.repeat(base, yaws.size) + (rng.normal(0, 1e-3, n_rows * yaws.size) if per_point else 0)
    return ContainerScan(seq, d, yaws, pitches if per_point else base, extra=extra or {})


def test_state_table_round_trip_is_exact():
    scans = [make_scan(85, extra={"note": ""}), make_scan(86, n_rows=6, per_point=True, extra={"note": "x y"}),
             make_scan(87, n_rows=3, extra={"note": "3"})]
    text = format_state_table(scans)
    back = parse_state_table(text)
    assert len(back) == 3 and all(a.equals(b) for a, b in zip(scans, back))
    assert back[1].pitches.size == 6 * 10 and back[0].pitches.size == 4  # the pitch form is kept
    assert format_state_table(back) == text
    assert back[0].extra == {"note": ""} and back[1].extra == {"note": "x y"}


def test_state_table_matches_table_1_layout():
    text = ("seq_num\tn_rows\tdistances/mm\tyaws/°\tpitches/°\n"
            "85\t2\t[1770.0, 1751.0, 1760.0, 8191.0]\t[109.0, 108.0]\t[-9.992795, -9.5]\n")
    (s,) = parse_state_table(text)
    assert s.seq_num == 85 and s.n_rows == 2 and s.distances[1, 0] == 1760.0
    assert s.valid.tolist() == [[True, True], [True, False]]
    # item r * n_yaw + k is row r at yaws[k]
    assert s.pitch_grid[1, 1] == -9.5 and s.yaw_grid[1, 1] == 108.0
    # x = r cos(pitch) cos(yaw) for the first point
    p = np.deg2rad(-9.992795)
    assert np.allclose(s.points()[0], [1770 * np.cos(p) * np.cos(np.deg2rad(109)),
                                       1770 * np.cos(p) * np.sin(np.deg2rad(109)), 1770 * np.sin(p)])


def test_columns_match_by_name_case_insensitive_and_extra_columns_kept():
    text = ("PITCHES/deg\tcomment\tSeq_Num\tYAWS\tDistances/mm\tN_ROWS\n"
            "[1.0]\thello\t7\t[50.0, 40.0]\t[100.0, 200.0]\t1\n")
    (s,) = parse_state_table(text)
    assert s.seq_num == 7 and s.distances.tolist() == [[100.0, 200.0]] and s.extra == {"comment": "hello"}


@pytest.mark.parametrize("line, field, words", [
    ("85\t2\t[1.0, 2.0, 3.0]\t[109.0, 108.0]\t[-9.0, -8.0]", "distances/mm", ["expected 4 numbers", "found 3"]),
    ("85\t2\t[1.0, abc, 3.0, 4.0]\t[109.0, 108.0]\t[-9.0, -8.0]", "distances/mm", ["item 1", "'abc'"]),
    ("85\t2\t[1.0, nan, 3.0, 4.0]\t[109.0, 108.0]\t[-9.0, -8.0]", "distances/mm", ["item 1", "finite"]),
    ("85\t2\t[1.0, 2.0, 3.0, 4.0]\t[109.0, 108.0]\t[-9.0, -8.0, -7.0]", "pitches/°", ["found 3"]),
    ("85\t2\t[1.0, 2.0, 3.0, 4.0]\t[109.0, 108.0]", "pitches/°", ["expected 5", "truncated"]),
    ("85\t2\t[1.0, 2.0, 3.0, 4.0\t[109.0, 108.0]\t[-9.0, -8.0]", "distances/mm", ["bracketed", "truncated"]),
    ("8x5\t2\t[1.0, 2.0, 3.0, 4.0]\t[109.0, 108.0]\t[-9.0, -8.0]", "seq_num", ["'8x5'"]),
    ("85\t2\t[1.0, -2.0, 3.0, 4.0]\t[109.0, 108.0]\t[-9.0, -8.0]", "distances/mm", ["negative"]),
])
def test_bad_table_lines_name_file_line_and_field(line, field, words):
    text = "seq_num\tn_rows\tdistances/mm\tyaws/°\tpitches/°\n" + "86\t1\t[5.0, 6.0]\t[109.0, 108.0]\t[1.0]\n" + line + "\n"
    with pytest.raises(DataFormatError) as e:
        parse_state_table(text, path="run3.tsv")
    msg = str(e.value)
    assert e.value.line == 3 and e.value.field == field and msg.startswith("run3.tsv, line 3, field")
    for w in words:
        assert w in msg


def test_missing_column_is_named():
    with pytest.raises(DataFormatError, match="missing column.*pitches") as e:
        parse_state_table("seq_num\tn_rows\tdistances/mm\tyaws/°\n1\t1\t[1.0]\t[1.0]\n", path="a.tsv")
    assert e.value.line == 1 and e.value.field == "pitches"


def test_skip_bad_lines_are_counted():
    good = format_state_table([make_scan(1), make_scan(2)])
    lines = good.splitlines()
    text = "\n".join([lines[0], lines[1], "3\t1\t[1.0]", lines[2]]) + "\n"
    rep = ReadReport()
    scans = parse_state_table(text, path="t.tsv", skip_bad=True, report=rep)
    assert [s.seq_num for s in scans] == [1, 2] and rep.n_skipped == 1 and rep.skipped[0][1] == 3


def test_scan_file_round_trip_is_exact():
    for scan in (make_scan(12), make_scan(13, per_point=True, extra={"operator": "sim"})):
        text = format_scan_file(scan)
        back = parse_scan_file(text)
        assert back.equals(scan) and format_scan_file(back) == text
    assert "# yaw_step: 1.0" in text and "# max_range_mm: 8191.0" in text


def _scan_text():
    return format_scan_file(make_scan(5, n_rows=2)).splitlines()


@pytest.mark.parametrize("edit, field, words", [
    (lambda ls: [l for l in ls if not l.startswith("# yaw_step")], "yaw_step", ["missing header"]),
    (lambda ls: ls[:-1], "n_rows", ["expected 20 point lines", "found 19"]),
    (lambda ls: ls[:8] + [ls[8].replace(ls[8].split()[0], "nan", 1)] + ls[9:], "r", ["finite"]),
    (lambda ls: ls[:8] + [" ".join(ls[8].split()[:5])] + ls[9:], "z", ["expected 6 numbers", "found 5"]),
    (lambda ls: ls[:9] + [" ".join(ls[9].split()[:3] + ["99999.0"] + ls[9].split()[4:])] + ls[10:], "x",
     ["disagrees"]),
])
def test_bad_scan_files_name_line_and_field(edit, field, words):
    with pytest.raises(DataFormatError) as e:
        parse_scan_file("\n".join(edit(_scan_text())) + "\n", path="s.scan")
    assert e.value.field == field and str(e.value).startswith("s.scan, line")
    for w in words:
        assert w in str(e.value)


def test_scan_dir_with_one_bad_file(tmp_path):
    for k in range(3):
        write_scan_file(tmp_path / f"s{k}.scan", make_scan(k))
    (tmp_path / "s1.scan").write_text("\n".join(_scan_text()[:-3]) + "\n")
    with pytest.raises(DataFormatError, match="s1.scan"):
        read_scan_dir(tmp_path)
    rep = ReadReport()
    scans = read_scans(tmp_path, skip_bad=True, report=rep)
    assert [s.seq_num for s in scans] == [0, 2] and rep.n_skipped == 1 and "s1.scan" in rep.skipped[0][0]


def test_pick_labels_round_trip_and_errors():
    labels = [PickLabel(1, 2, 0, "success"), PickLabel(2, 3, None, "robot_moved"),
              PickLabel(3, 4, 1, "dropped, then rolled")]
    text = format_pick_labels(labels)
    assert parse_pick_labels(text) == labels and format_pick_labels(parse_pick_labels(text)) == text
    with pytest.raises(DataFormatError) as e:
        parse_pick_labels("before_seq,after_seq,label,mode\n1,2,0,x\n2,3,2,y\n", path="l.csv")
    assert (e.value.line, e.value.field) == (3, "label")
    with pytest.raises(DataFormatError) as e:
        parse_pick_labels("before_seq,after_seq,mode\n", path="l.csv")
    assert e.value.field == "label"
    with pytest.raises(DataFormatError, match="first on line 2") as e:  # one pick, two verdicts
        parse_pick_labels("before_seq,after_seq,label,mode\n1,2,0,x\n2,3,1,y\n1,2,1,z\n", path="l.csv")
    assert e.value.line == 4


def test_fast_scan_reader_agrees_with_the_strict_one(monkeypatch):
    # numpy's C reader is the fast path; the line-by-line reader (kept for its error messages) is
    # the second implementation it must agree with, bit for bit
    import graspkit.io.container_scans as cs

    texts = [format_scan_file(make_scan(12)), format_scan_file(make_scan(13, per_point=True))]
    fast = [parse_scan_file(t) for t in texts]
    monkeypatch.setattr(cs, "_fast_point_lines", lambda lines: None)
    strict = [parse_scan_file(t) for t in texts]
    for a, b in zip(fast, strict):
        assert a.equals(b) and np.array_equal(a.distances, b.distances) and np.array_equal(a.pitches, b.pitches)


@pytest.mark.parametrize("bad", ["1e999", "0x10", "1_000", "#"])
def test_what_the_fast_reader_refuses_goes_to_the_strict_one(bad):
    from graspkit.io.container_scans import _fast_point_lines

    lines = _scan_text()[6:]
    assert _fast_point_lines(lines) is not None and _fast_point_lines(lines).shape == (len(lines), 6)
    broken = lines[:3] + [" ".join([bad] + lines[3].split()[1:])] + lines[4:]
    assert _fast_point_lines(broken) is None or np.array_equal(
        _fast_point_lines(broken)[3, 0], float(bad))  # accepted only as the number Python reads


def test_binary_scan_round_trip_is_exact_and_read_like_a_scan_file(tmp_path):
    from graspkit.io.container_scans import parse_scan_npz, read_scan_file, read_scans, write_scan_file

    for k, scan in enumerate((make_scan(12), make_scan(13, per_point=True, extra={"operator": "sim"}))):
        write_scan_file(tmp_path / f"s{k}.npz", scan)
        write_scan_file(tmp_path / f"s{k}.scan", scan)
        assert read_scan_file(tmp_path / f"s{k}.npz").equals(scan)
        assert parse_scan_npz((tmp_path / f"s{k}.npz").read_bytes()).equals(read_scan_file(tmp_path / f"s{k}.scan"))
    assert [s.seq_num for s in read_scans(tmp_path)] == [12, 12, 13, 13]  # a folder of both kinds


def _npz(**arrays):
    import io as _io

    base = {"seq_num": np.int64(3), "distances": np.full((4, 5), 1000.0), "yaws": np.arange(5.0),
            "pitches": np.arange(4.0), "max_range_mm": np.float64(8191)}
    base.update(arrays)
    buf = _io.BytesIO()
    np.savez(buf, **{k: v for k, v in base.items() if v is not None})
    return buf.getvalue()


@pytest.mark.parametrize("data, field, words", [
    (_npz(yaws=None), "yaws", ["missing array"]),
    (_npz(distances=np.full((4, 6), 1.0)), "distances", ["(n_rows, 5)"]),
    (_npz(pitches=np.arange(3.0)), "pitches", ["4 (per row)"]),
    (_npz(distances=np.where(np.eye(4, 5) > 0, np.nan, 1.0)), "distances", ["finite"]),
    (_npz(distances=np.full((4, 5), -1.0)), "distances", ["negative"]),
    (_npz(seq_num=np.float64(2.5)), "seq_num", ["integer"]),
    (_npz(max_range_mm=np.float64(0)), "max_range_mm", ["> 0"]),
    (_npz(extra=np.str_("[1, 2]")), "extra", ["JSON object"]),
    (_npz(distances=np.array([["a"] * 5] * 4)), "distances", ["numbers"]),
    (b"PK\x03\x04 truncated", None, ["not a binary scan"]),
])
def test_bad_binary_scans_name_the_array(data, field, words):
    from graspkit.io.container_scans import parse_scan_npz

    with pytest.raises(DataFormatError) as e:
        parse_scan_npz(data, path="b.npz")
    assert e.value.field == field and str(e.value).startswith("b.npz")
    for w in words:
        assert w in str(e.value)


def test_a_pickled_array_in_a_binary_scan_is_refused_not_loaded():
    import io as _io

    from graspkit.io.container_scans import parse_scan_npz

    buf = _io.BytesIO()
    np.savez(buf, seq_num=np.int64(1), distances=np.array([{"a": 1}], dtype=object), yaws=np.arange(1.0),
             pitches=np.arange(1.0), max_range_mm=np.float64(8191))
    with pytest.raises(DataFormatError, match="not a binary scan"):
        parse_scan_npz(buf.getvalue(), path="evil.npz")
