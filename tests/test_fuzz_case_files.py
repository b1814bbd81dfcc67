"""Property-based test: random and mutated case files never give a traceback.

Validation only (no simulation runs): ``mpsflow show FILE`` must exit 0 (valid) or 2
(invalid, one line naming the problem) whatever the file holds.
"""

from __future__ import annotations

import tomllib

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mpsflow.cli import main
from mpsflow.config import resolve_parameters, to_toml

KEYS = ["particle_distance", "end_time", "cfl", "dt", "beta", "re_gradient", "gravity", "scheme",
        "gradient", "kind", "name", "gotoh-1999",
        "turbulence", "sps", "solver", "output", "probes", "geometry", "dim", "case",
        "viscosity", "health", "unknown_key", "sps.cs", "ünïcødé", ""]

scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-10**12, 10**12),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e-300, 1e300, -0.0, 5e-324]),
    st.text(max_size=12), st.sampled_from(["dam-break", "hydrostatic", "sps", "none"]),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=4),
                            st.dictionaries(st.sampled_from(KEYS), inner, max_size=4)),
    max_leaves=12,
)


def toml_text(tree: dict) -> str | None:
    """A TOML document for ``tree``, or None when TOML cannot hold it (None values)."""
    from mpsflow.schema import toml_key, toml_value

    lines = []
    try:
        for key, value in tree.items():
            if value is None:
                continue
            lines.append(f"{toml_key(key)} = {toml_value(value)}")
    except TypeError:
        return None
    return "\n".join(lines) + "\n"


def check(path, capsys) -> None:
    try:
        code = main(["show", str(path)])
    except SystemExit as exc:  # pragma: no cover - main never exits
        raise AssertionError(f"SystemExit {exc.code}") from None
    captured = capsys.readouterr()
    assert code in (0, 2), captured.err
    assert "Traceback" not in captured.err
    if code == 2:
        assert captured.err.startswith("mpsflow: error: ")
        assert len(captured.err.strip().splitlines()) == 1


settings_ = settings(max_examples=150, deadline=None,
                     suppress_health_check=[HealthCheck.function_scoped_fixture])


@settings_
@given(tree=st.dictionaries(st.sampled_from(KEYS), values, max_size=6),
       case=st.sampled_from(["dam-break", "hydrostatic", "nope", None, 3]))
def test_random_case_files(tmp_path, capsys, tree, case):
    if case is not None:
        tree = {"case": case, **tree}
    text = toml_text(tree)
    if text is None:
        return
    path = tmp_path / "case.toml"
    path.write_text(text, encoding="utf-8")
    check(path, capsys)


BASE = to_toml(resolve_parameters("dam-break"), commented=False)


@settings_
@given(cut=st.integers(0, len(BASE)), junk=st.text(max_size=20),
       line=st.integers(0, 80), replacement=values)
def test_mutated_case_files(tmp_path, capsys, cut, junk, line, replacement):
    """Truncations and insertions of a valid file, and one key's value replaced."""
    path = tmp_path / "case.toml"
    path.write_text(BASE[:cut] + junk + BASE[cut:], encoding="utf-8")
    check(path, capsys)
    lines = BASE.splitlines()
    i = line % len(lines)
    if " = " in lines[i] and replacement is not None:
        from mpsflow.schema import toml_value

        try:
            lines[i] = lines[i].split(" = ")[0] + " = " + toml_value(replacement)
        except TypeError:
            return
        path.write_text("\n".join(lines), encoding="utf-8")
        check(path, capsys)


def test_deeply_nested_and_huge_files(tmp_path, capsys):
    path = tmp_path / "case.toml"
    path.write_text('case = "dam-break"\n' + "[a" + ".a" * 200 + "]\nx = 1\n")
    check(path, capsys)
    path.write_text('case = "dam-break"\nparticle_distance = ' + "9" * 400 + "\n")
    check(path, capsys)
    path.write_text('case = "dam-break"\nend_time = 1e400\n')
    assert tomllib.loads(path.read_text())["end_time"] == float("inf")
    check(path, capsys)
    path.write_bytes(b'case = "dam-break"\n\xff\xfe\x00junk')
    check(path, capsys)
