"""Reading input files: regular files only, a size cap, UTF-8 with or without a BOM,
deep TOML nesting, tiny or backward time steps, and messages that quote little."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import exoctl
from conftest import PACKAGE_CSV
from exoctl import ConfigError, Scenario, _io, reference
from exoctl._validate import QUOTE_LIMIT, shown

HEADER = "time_s,hip_flexion_rad,knee_flexion_rad\n"


def _csv(tmp_path: Path, rows: str, name: str = "ref.csv") -> Path:
    path = tmp_path / name
    path.write_text(HEADER + rows, encoding="utf-8")
    return path


@pytest.mark.parametrize("kind", ["directory", "fifo", "dev-zero-symlink"])
@pytest.mark.parametrize("loader", ["reference", "scenario"])
def test_only_regular_files_are_read(tmp_path: Path, kind: str, loader: str) -> None:
    path = tmp_path / ("in.csv" if loader == "reference" else "in.toml")
    expected = {"directory": "a directory", "fifo": "a FIFO", "dev-zero-symlink": "a character"}
    if kind == "directory":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)  # opening it must not wait for a writer
    else:
        path.symlink_to("/dev/zero")  # reading it would never end
    load = reference.load_csv if loader == "reference" else Scenario.load
    with pytest.raises(ConfigError, match=f"^{path}: {expected[kind]}.*not a regular file"):
        load(path)


@pytest.mark.parametrize("kind", ["directory", "fifo"])
def test_a_write_never_replaces_what_is_not_a_regular_file(tmp_path: Path, kind: str) -> None:
    # The rename onto the target deleted whatever was there: as root, Result.to_sto
    # ("/dev/full") replaced the device with a file; a directory gave an error that named
    # the temporary file.
    path = tmp_path / "out.sto"
    if kind == "directory":
        path.mkdir()
    else:
        os.mkfifo(path)
    res = exoctl.simulate(Scenario.paper().replace(duration=0.01))
    expected = {"directory": "a directory", "fifo": "a FIFO"}[kind]
    with pytest.raises(ConfigError, match=f"^{path}: {expected}, not a regular file"):
        res.to_sto(path)
    with pytest.raises(ConfigError, match="not a regular file"):
        Scenario.paper().save(path)
    assert path.is_dir() if kind == "directory" else path.is_fifo()
    assert [p.name for p in tmp_path.iterdir()] == ["out.sto"]  # no temporary file left
    link = tmp_path / "link.sto"
    link.symlink_to(tmp_path / "elsewhere.sto")
    res.to_sto(link)  # a symlink is replaced, as before
    assert link.is_file() and not link.is_symlink()


def test_size_cap(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    big = tmp_path / "big.toml"
    with big.open("wb") as f:  # sparse: no disk space used
        f.truncate(_io.MAX_SCENARIO_BYTES + 1)
    with pytest.raises(ConfigError, match=r"big.toml: larger than 1048576 bytes \(1 MiB\)"):
        Scenario.load(big)
    path = _csv(tmp_path, "0,0,0\n0.1,0,0\n")
    assert len(_io.read_text(path, max_bytes=path.stat().st_size)) == path.stat().st_size
    with pytest.raises(ConfigError, match="larger than"):
        _io.read_text(path, max_bytes=path.stat().st_size - 1)
    assert _io.MAX_REFERENCE_BYTES == 64 * 2**20  # documented in _io and reliability.md


def test_utf8_with_a_byte_order_mark_is_accepted(tmp_path: Path) -> None:
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbf" + PACKAGE_CSV.read_bytes())
    assert np.array_equal(reference.load_csv(path).q, reference.load_bundled().q)
    toml = tmp_path / "bom.toml"
    toml.write_bytes(b"\xef\xbb\xbf" + Scenario.paper().to_toml().encode())
    assert Scenario.load(toml) == Scenario.paper()
    mot = tmp_path / "bom.mot"
    mot.write_bytes(
        b"\xef\xbb\xbfinDegrees=no\nendheader\ntime\thip_flexion_r\tknee_angle_r\n0\t0\t0\n1\t0\t0\n"
    )
    assert len(reference.load_mot(mot)) == 2


def test_other_encodings_name_file_line_and_column(tmp_path: Path) -> None:
    path = tmp_path / "latin1.csv"
    path.write_bytes(HEADER.encode() + b"0,0,0\n0.1,0,\xe9\n")
    with pytest.raises(
        ConfigError, match=r"latin1.csv: line 3: not UTF-8 text \(byte 0xe9 at column 7\)"
    ):
        reference.load_csv(path)
    utf16 = tmp_path / "s.toml"
    utf16.write_bytes('controller = "csmc"\n'.encode("utf-16"))
    with pytest.raises(ConfigError, match=r"s.toml: line 1: not UTF-8"):
        Scenario.load(utf16)


@pytest.mark.parametrize(
    "value",
    ["[" * 5000 + "]" * 5000, "{a = " * 3000 + "1" + "}" * 3000, "[" * 33 + "]" * 33],
)
def test_deeply_nested_toml_names_the_line(tmp_path: Path, value: str) -> None:
    path = tmp_path / "deep.toml"
    path.write_text(f'controller = "csmc"\n\n[params]\nc = {value}\n')
    with pytest.raises(ConfigError, match=r"deep.toml: line 4: .*nested deeper than 32 levels"):
        Scenario.load(path)


@pytest.mark.parametrize(
    "key",
    [
        ".".join(["a"] * 50_000),  # the report's 100 kB file that took ~10 GB to parse
        ".".join(["a"] * 33),
        " . ".join(['"a"'] * 33),  # quoted parts and blanks around the dots
        "[" + ".".join(["a"] * 33) + "]",  # a table header
    ],
)
def test_dotted_key_with_too_many_parts_names_the_line(tmp_path: Path, key: str) -> None:
    path = tmp_path / "dotted.toml"
    line = f"{key}\nx = 1" if key.startswith("[") else f"{key} = 1"
    path.write_text(f'controller = "csmc"\n\n{line}\n')
    with pytest.raises(
        ConfigError, match=r"dotted.toml: line 3: a key with more than 32 dotted parts"
    ):
        Scenario.load(path)


def test_dots_in_numbers_strings_and_short_keys_are_not_nesting() -> None:
    many = ".".join(["a"] * 40)
    text = (
        f'a.b = 1.5\nx = [1.5, 2.5, 3.5e3, 1979-05-27T07:32:00.5]\ns = "{many}"\n'
        f"# {many}\n[t.u]\nv = {{w.y = 0.5, z = 1.0}}\n"
    )
    assert _io._too_deep(text, 2) is None
    assert _io._too_deep(".".join(["a"] * 3) + " = 1", 2) == (1, "dotted")


def test_brackets_in_strings_and_comments_are_not_nesting(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    brackets = "[" * 100
    text = Scenario.paper().replace(reference=Scenario.paper().reference).to_toml()
    text += f"# {brackets}\n"
    path.write_text(text.replace("[leg]", f"[leg] # {brackets}"))
    assert Scenario.load(path) == Scenario.paper()
    assert _io._too_deep(f'a = "{brackets}\\"{brackets}"\nb = [[1]]\n', 3) is None
    assert _io._too_deep(f"a = '''\n{brackets}\n'''\nb = [[[[1]]]]\n", 3) == (4, "nesting")
    assert _io._too_deep(f'a = """{brackets}\n"""\nb = [[[[1]]]]\n', 3) == (3, "nesting")


@pytest.mark.parametrize(
    ("rows", "message"),
    [
        # 1e-310 s steps would make 2 pi / period overflow: refused as a time step.
        (
            "".join(f"{k * 1e-310!r},0.1,0.2\n" for k in range(30)),
            r"line 3: a time step of 1e-310 s is below 1e-06 s",
        ),
        ("0,0,0\n0.1,0,0\n0.05,0,0\n", r"line 4: time must be strictly increasing; t = 0.05 s"),
        ("0,0,0\n0.1,0,0\n0.1,0,0\n", r"line 4: time must be strictly increasing"),
        ("0,0,0\ninf,0,0\n", r"line 3: time is not finite"),
        ("0,0,0\n\n0.1,0,nan\n", r"line 4: knee angle is not finite"),
    ],
)
def test_bad_time_steps_name_file_and_line(tmp_path: Path, rows: str, message: str) -> None:
    path = _csv(tmp_path, rows)
    with pytest.raises(ConfigError, match=f"^{path}: {message}"):
        reference.load_csv(path)


def test_tiny_time_step_in_a_scenario_is_a_config_error(tmp_path: Path) -> None:
    path = _csv(tmp_path, "".join(f"{k * 1e-310!r},0.1,0.2\n" for k in range(30)))
    spec = Scenario.paper().reference.__class__(path=str(path), checks=False)
    with pytest.raises(ConfigError, match="line 3: a time step"):
        spec.fit()


def test_fit_of_degenerate_times_is_a_config_error() -> None:
    t = np.arange(30) * 1e-300
    with pytest.raises(ConfigError):
        reference.fit_fourier(t, np.zeros((2, 30)), harmonics=3, period=1e-308)


def test_shown_cuts_long_values() -> None:
    assert shown("abc") == "'abc'"
    long = shown("x" * 5_000_000)
    assert len(long) < QUOTE_LIMIT + 30
    assert long.endswith("... (5000002 characters)")


def test_messages_quote_at_most_about_80_characters(tmp_path: Path) -> None:
    huge = "x" * 5_000_000
    toml = tmp_path / "s.toml"
    toml.write_text(f'controller = "{huge[:500_000]}"\n')
    with pytest.raises(ConfigError) as info:
        Scenario.load(toml)
    assert len(str(info.value)) < 300
    mot = tmp_path / "s.mot"
    mot.write_text(f"inDegrees=yes\nendheader\ntime\thip_flexion_r\tknee_angle_r\n0\t{huge}\t0\n")
    with pytest.raises(ConfigError, match=r"line 4: hip_flexion_r is not a number") as info:
        reference.load_mot(mot)
    assert len(str(info.value)) < 300
    with pytest.raises(ConfigError) as info:
        reference.load_csv(_csv(tmp_path, f"0,0,{huge[:100_000]}\n"))
    assert "line 2: knee_flexion_rad is not a number" in str(info.value)
    assert len(str(info.value)) < 300
    bad_header = tmp_path / "h.csv"
    bad_header.write_text("t" * 100_000 + ",b,c\n0,0,0\n")
    with pytest.raises(ConfigError, match="expected the header") as info:
        reference.load_csv(bad_header)
    assert len(str(info.value)) < 300


def test_study_and_tune_messages_quote_at_most_about_80_characters(tmp_path: Path) -> None:
    # Their messages quoted values whole: a 1 MiB file could make a 1 MB message.
    big = "x" * 500_000
    space = "[space.csmc]\nq_c = {low = 1, high = 2}\n[train]\n[heldout]\n"
    study_cases = [
        f'[[factors]]\nfield = "{big}"\ngrid = [1]\n',
        f'[[factors]]\nfield = "controller"\nchoice = ["{big}"]\n',
        f'[study]\n"{big}" = 1\n',
    ]
    tune_cases = [f'[tune]\nsampler = "{big}"\n{space}', f'[tune]\n"{big}" = 1\n{space}']
    for i, text in enumerate(study_cases + tune_cases):
        path = tmp_path / f"{i}.toml"
        path.write_text(text)
        load = exoctl.Study.load if i < len(study_cases) else exoctl.tuning.TuneSpec.load
        with pytest.raises(ConfigError) as info:
            load(path)
        assert "characters)" in str(info.value) and len(str(info.value)) < 500, i


def test_a_symlink_loop_is_a_config_error_to_read_and_an_oserror_to_resolve(
    tmp_path: Path,
) -> None:
    import errno

    (tmp_path / "a.csv").symlink_to("b.csv")
    (tmp_path / "b.csv").symlink_to("a.csv")
    with pytest.raises(ConfigError, match="a symlink loop, not a file"):
        _io.read_text(tmp_path / "a.csv")
    with pytest.raises(OSError, match="symlink loop") as info:
        _io.resolve_path(tmp_path / "a.csv")
    assert info.value.errno == errno.ELOOP
    (tmp_path / "s.toml").write_text('[reference]\npath = "a.csv"\n')
    with pytest.raises(ConfigError, match=r"(?i)symlink loop"):
        Scenario.load(tmp_path / "s.toml")


def test_a_nul_in_a_file_name_is_a_config_error(tmp_path: Path) -> None:
    bad = tmp_path / "x\0.csv"
    with pytest.raises(ConfigError, match="cannot contain a NUL"):
        _io.read_text(bad)
    with pytest.raises(ConfigError, match="cannot contain a NUL"):
        _io.atomic_write(bad, "text")
    with pytest.raises(ConfigError, match="cannot contain a NUL"):
        reference.load(bad)
    assert list(tmp_path.iterdir()) == []


def test_a_file_name_of_another_type_is_a_config_error(tmp_path: Path) -> None:
    sc = exoctl.Scenario.paper().replace(duration=0.01)
    result = exoctl.simulate(sc)
    with pytest.raises(ConfigError, match=r"Result\.to_sto path must be a str or a pathlib\.Path"):
        result.to_sto(b"x.sto")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="path must be a str"):
        _io.atomic_write(5, "text")  # type: ignore[arg-type]


def test_a_nul_in_a_scenario_file_name_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot contain a NUL"):
        Scenario.from_dict({"reference": {"path": "a\0.csv"}}, base_dir=tmp_path)
    with pytest.raises(ConfigError, match="cannot contain a NUL"):
        exoctl.ReferenceSpec(path="/tmp/a\0.csv")
