"""docs/model.md, the model document users read: its required sections exist, every citation of
it elsewhere in the repository names one of its sections, it never points at internal
material, and its data tables agree with the packaged data files."""

import csv
import math
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "model.md"

REQUIRED_HEADINGS = (
    "Units and constants",
    "Vehicle",
    "Motor catalogue",
    "Equations of motion",
    "Phases and end of flight",
    "Orbit",
    "Target orbit",
    "Reference trajectory",
    "Selection and coast sweep",
    "Design",
    "Payload",
    "Dispersions",
    "Calibration",
    "The study and its restoration",
    "Decisions where the study is silent",
)

# Where other text cites the document: the package, the experiments and the READMEs.
CITING_DIRS = ("ascent_jax", "experiments")
CITING_FILES = ("README.md", "benchmarks/README.md")
TEXT_SUFFIXES = {".py", ".md", ".txt", ".toml", ".csv", ".cfg", ".ini", ".rst", ".json"}
G0_KMS2 = 9.80665e-3


def _doc_text() -> str:
    assert DOC.is_file(), f"{DOC} is missing"
    return DOC.read_text(encoding="utf-8")


def _headings(text: str) -> list[str]:
    """Titles of the level-2 headings ("## Title"), outside fenced code blocks."""
    out, fenced = [], False
    for line in text.splitlines():
        if line.lstrip().startswith("```"):
            fenced = not fenced
            continue
        m = re.match(r"^## (?!#)(.+?)\s*#*\s*$", line)
        if m and not fenced:
            out.append(m.group(1).strip())
    return out


def _section(text: str, title: str) -> str:
    """The body of the level-2 section `title`, up to the next level-2 heading."""
    m = re.search(rf"^## {re.escape(title)}\s*$(.*?)(?=^## |\Z)", text, re.M | re.S)
    assert m, f"section {title!r} not found"
    return m.group(1)


def _slug(title: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    s = re.sub(r"[^\w\- ]", "", title.strip().lower())
    return s.replace(" ", "-")


def _tables(body: str) -> list[list[list[str]]]:
    """Markdown tables of `body`: lists of rows of stripped cells, header first (the
    separator row dropped)."""
    tables, current = [], []
    for line in body.splitlines() + [""]:
        stripped = line.strip()
        if stripped.startswith("|"):
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", stripped.strip("|"))]
            if not all(re.fullmatch(r":?-{3,}:?", c) for c in cells if c):
                current.append(cells)
        elif current:
            tables.append(current)
            current = []
    return tables


def _table_with(body: str, first_header: str) -> tuple[list[str], list[list[str]]]:
    for table in _tables(body):
        if table and table[0] and table[0][0].lower() == first_header.lower():
            return table[0], table[1:]
    raise AssertionError(f"no table whose first column is {first_header!r}")


def _plain(cell: str) -> str:
    """A table cell without emphasis, quotes or code marks; the Unicode minus as '-'."""
    return cell.replace("**", "").replace("`", "").strip().strip('"').replace("−", "-").strip()


# --------------------------------------------------------------------------------------------
# 1. The required sections


def test_required_headings_exist():
    headings = _headings(_doc_text())
    missing = [h for h in REQUIRED_HEADINGS if h not in headings]
    assert not missing, f"docs/model.md lacks the sections {missing}; it has {headings}"
    duplicated = sorted({h for h in headings if headings.count(h) > 1})
    assert not duplicated, f"docs/model.md repeats the sections {duplicated}"


# --------------------------------------------------------------------------------------------
# 2. Citations of the document elsewhere name existing sections

# docs/model.md, "Title"  |  docs/model.md, \"Title\"  |  docs/model.md, Title  (optionally
# "section" before the title; the title may start on the next line).
_CITATION = re.compile(r"docs/model\.md,\s*(?:section\s+)?(?P<quote>\\?[\"“])?")
_ANCHOR = re.compile(r"docs/model\.md#(?P<anchor>[\w\-]+)")
# Adjacent Python string literals split across lines: "... and its "\n    "restoration".
_JOIN = re.compile(r"(?<!\\)\"[ \t]*\n[ \t]*[rRuUfF]{0,2}\"")


def _join_literals(text: str) -> str:
    """`text` with adjacent string literals split across lines merged (the quotes between them
    dropped, the line break kept, so that line numbers stay right)."""
    return _JOIN.sub("\n", text)


def _citing_files() -> list[Path]:
    files = [ROOT / name for name in CITING_FILES if (ROOT / name).is_file()]
    for name in CITING_DIRS:
        base = ROOT / name
        if not base.is_dir():
            continue
        for path in sorted(base.rglob("*")):
            if (path.is_file() and path.suffix in TEXT_SUFFIXES
                    and "__pycache__" not in path.parts):
                files.append(path)
    return files


def _citations(text: str, headings: list[str]) -> list[tuple[int, str, str | None]]:
    """(line, cited text, matched heading or None) of every citation of a section."""
    found = []
    by_length = sorted(headings, key=len, reverse=True)
    for m in _CITATION.finditer(text):
        line = text.count("\n", 0, m.start()) + 1
        rest = text[m.end():]
        if m.group("quote"):
            end = re.search(r"\\?[\"”]", rest)
            title = re.sub(r"\s+", " ", rest[: end.start()] if end else rest[:80]).strip()
            found.append((line, title, title if title in headings else None))
        else:
            words = re.sub(r"\s+", " ", rest[:120])
            hit = next((h for h in by_length if words.startswith(h)
                        and not words[len(h): len(h) + 1].isalnum()), None)
            found.append((line, words[:60], hit))
    slugs = {_slug(h): h for h in headings}
    for m in _ANCHOR.finditer(text):
        line = text.count("\n", 0, m.start()) + 1
        found.append((line, "#" + m.group("anchor"), slugs.get(m.group("anchor"))))
    return found


def test_citation_parser_reads_every_form():
    headings = list(REQUIRED_HEADINGS)
    text = ('see (docs/model.md, "Equations of motion").\n'
            'x = "(docs/model.md, \\"The study and its "\n    "restoration\\")"\n'
            "(docs/model.md, Target orbit) and docs/model.md, Calibration.\n"
            "(docs/model.md,\n\"Design\") [x](docs/model.md#payload) docs/model.md, \"Nope\"\n")
    cites = _citations(_join_literals(text), headings)
    assert [c[2] for c in cites] == ["Equations of motion", "The study and its restoration",
                                    "Target orbit", "Calibration", "Design", None, "Payload"]


def test_citations_name_existing_sections():
    headings = _headings(_doc_text())
    bad, seen = [], 0
    for path in _citing_files():
        try:
            text = path.read_text(encoding="utf-8")
        except (UnicodeDecodeError, OSError):
            continue
        if "docs/model.md" not in text:
            continue
        if path.suffix == ".py":
            text = _join_literals(text)
        for line, cited, heading in _citations(text, headings):
            seen += 1
            if heading is None:
                bad.append(f"{path.relative_to(ROOT)}:{line}: {cited!r}")
    assert not bad, ("citations of docs/model.md that name no section of it:\n  "
                     + "\n  ".join(bad) + f"\nsections: {headings}")
    assert seen > 0, "no citation of docs/model.md found; the scan itself is broken"


# --------------------------------------------------------------------------------------------
# 3. Users never see internal material


def test_no_internal_references():
    text = _doc_text()
    spec = [m.group(0) for m in re.finditer(r"\bSPEC\b", text, re.I)]
    assert not spec, f"docs/model.md mentions {spec!r}; it must stand on its own"
    assert not re.search(r"issue\s*#", text, re.I), "docs/model.md cites an issue number"
    assert "shared/" not in text, "docs/model.md points at the internal shared/ folder"


def test_user_facing_text_cites_no_internal_notes():
    """The package, the experiments, the READMEs and every command's --help cite docs/model.md,
    never the internal notes ("SPEC"), which users cannot follow."""
    import argparse

    from ascent_jax.cli import build_parser

    internal = re.compile(r"\bSPEC\b")
    bad = [f"{path.relative_to(ROOT)}:{text.count(chr(10), 0, m.start()) + 1}"
           for path in _citing_files()
           for text in [path.read_text(encoding="utf-8", errors="replace")]
           for m in internal.finditer(text)]
    parser = build_parser()
    helps = [("python -m ascent_jax", parser.format_help())]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps += [(f"{name} --help", sub.format_help())
                      for name, sub in action.choices.items()]
    assert len(helps) > 5, "the subcommands were not found; the scan itself is broken"
    bad += [name for name, text in helps if internal.search(text)]
    assert not bad, f"internal citations in user-facing text: {bad}"


# --------------------------------------------------------------------------------------------
# 4. The motor table is motors.csv


def _catalogue_rows() -> dict[str, dict[str, str]]:
    path = ROOT / "ascent_jax" / "data" / "motors.csv"
    with open(path, encoding="utf-8-sig", newline="") as fh:
        return {row["code"].strip(): row for row in csv.DictReader(fh)}


def _column(header: list[str], *names: str) -> int:
    low = [h.lower() for h in header]
    for name in names:
        if name.lower() in low:
            return low.index(name.lower())
    raise AssertionError(f"motor table has no column {names[0]!r}; columns: {header}")


def _numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(r"\d+(?:\.\d+)?", text)]


def _alternatives(cell: str) -> tuple[set[float], set[float]]:
    """(Isp alternatives, ṁ alternatives) of an 'alternatives' cell such as
    'Isp 204 s' or 'ṁ 202.71, 220.71 kg/s' or 'Isp 204 s; ṁ 1.5 kg/s'."""
    isp, mdot = set(), set()
    for part in re.split(r";", _plain(cell)):
        part = part.strip()
        if part.lower().startswith("isp"):
            isp |= set(_numbers(part[3:]))
        elif part.startswith(("ṁ", "mdot")):
            mdot |= set(_numbers(part.removeprefix("ṁ").removeprefix("mdot")))
        elif part not in ("", "—", "-"):
            raise AssertionError(f"cannot read the alternatives {cell!r}")
    return isp, mdot


def _close(a: float, b: float, rel: float = 1e-12) -> bool:
    return math.isclose(a, b, rel_tol=rel, abs_tol=0.0)


def test_motor_table_matches_catalogue_file():
    header, rows = _table_with(_section(_doc_text(), "Motor catalogue"), "code")
    c_isp = _column(header, "Isp (s)")
    c_mdot = _column(header, "ṁ (kg/s)")
    c_isp_p = _column(header, "Isp printed")
    c_mdot_p = _column(header, "ṁ printed")
    c_alt = _column(header, "alternatives")
    catalogue = _catalogue_rows()
    table = {}
    for row in rows:
        code = _plain(row[0])
        assert code not in table, f"motor {code} appears twice in the table"
        table[code] = row
    assert sorted(table) == sorted(catalogue), (
        f"table codes {sorted(table)} differ from motors.csv {sorted(catalogue)}")
    for code, ref in catalogue.items():
        row = table[code]
        isp, mdot = float(_plain(row[c_isp])), float(_plain(row[c_mdot]))
        assert _close(isp, float(ref["isp_s"])), f"{code}: Isp {isp} ≠ {ref['isp_s']}"
        assert _close(mdot, float(ref["mdot_kgs"])), f"{code}: ṁ {mdot} ≠ {ref['mdot_kgs']}"
        assert _plain(row[c_isp_p]) == ref["isp_printed"].strip(), f"{code}: printed Isp"
        assert _plain(row[c_mdot_p]) == ref["mdot_printed"].strip(), f"{code}: printed ṁ"
        alt_isp, alt_mdot = _alternatives(row[c_alt])
        want_isp = {float(x) for x in ref["isp_alternatives"].split(";") if x.strip()}
        want_mdot = {float(x) for x in ref["mdot_alternatives"].split(";") if x.strip()}
        assert alt_isp == want_isp, f"{code}: Isp alternatives {alt_isp} ≠ {want_isp}"
        assert alt_mdot == want_mdot, f"{code}: ṁ alternatives {alt_mdot} ≠ {want_mdot}"
        # A value marked as restored (bold) is exactly one that differs from its print.
        restored = float(ref["isp_s"]) != float(ref["isp_printed"])
        assert ("**" in row[c_isp]) == restored, f"{code}: bold marks on Isp"
        restored = float(ref["mdot_kgs"]) != float(ref["mdot_printed"])
        assert ("**" in row[c_mdot]) == restored, f"{code}: bold marks on ṁ"


def test_motor_table_thrust_and_burn_time():
    import ascent_jax as aj

    propellant = [float(x) for x in aj.Vehicle.from_shares(warn=False).propellant_kg]
    header, rows = _table_with(_section(_doc_text(), "Motor catalogue"), "code")
    c_isp, c_mdot = _column(header, "Isp (s)"), _column(header, "ṁ (kg/s)")
    c_thrust = _column(header, "thrust (kN)")
    c_burn = _column(header, "burn time (s)")
    for row in rows:
        code = _plain(row[0])
        isp, mdot = float(_plain(row[c_isp])), float(_plain(row[c_mdot]))
        thrust = mdot * G0_KMS2 * isp
        assert abs(float(_plain(row[c_thrust])) - thrust) <= 0.05 + 1e-9, f"{code}: thrust"
        burn = propellant[int(code[0]) - 1] / mdot
        assert abs(float(_plain(row[c_burn])) - burn) <= 0.005 + 1e-9, f"{code}: burn time"


# --------------------------------------------------------------------------------------------
# 5. The study's Table 6 is study_table6.csv


def test_study_table6_matches_data_file():
    from ascent_jax.study import TABLE6_COLUMNS, study_table6

    header, rows = _table_with(_section(_doc_text(), "The study and its restoration"),
                               "coast (s)")
    assert len(header) == 1 + len(TABLE6_COLUMNS), f"Table 6 columns: {header}"
    data = study_table6()
    assert len(rows) == len(data), f"Table 6 has {len(rows)} rows; the data file {len(data)}"
    for row, ref in zip(rows, data, strict=True):
        assert float(_plain(row[0])) == ref.coast_s
        printed = [_plain(c) for c in row[1:]]
        assert printed == [ref.printed[c] for c in TABLE6_COLUMNS], (
            f"coast {ref.coast_s:g}: {printed} ≠ {[ref.printed[c] for c in TABLE6_COLUMNS]}")


@pytest.mark.parametrize("title", ["Target orbit", "Payload"])
def test_key_numbers_are_stated(title):
    body = _section(_doc_text(), title)
    wanted = {"Target orbit": ("6478.14", "6578.14", "6477", "1 km"),
              "Payload": ("12,750 kg", "50°, 89°", "1 %", "0.2")}[title]
    missing = [w for w in wanted if w not in body]
    assert not missing, f"section {title!r} does not state {missing}"


def test_commands_shown_to_copy_name_config_files_that_exist():
    # The README, the experiments' --help and the command line's own texts show commands to
    # copy from the repository's root: each configuration file they name is there (FILE.toml
    # is the placeholder).
    named = []
    for path in [*(ROOT / d for d in CITING_FILES), *ROOT.glob("experiments/*.py"),
                 *ROOT.glob("ascent_jax/cli/*.py")]:
        for name in re.findall(r"--config[ =]+([^\s`)'\"]+\.toml)", path.read_text("utf-8")):
            if name != "FILE.toml":
                named.append((path.relative_to(ROOT), name))
    assert named, "the README shows a configuration file"
    missing = [(str(path), name) for path, name in named if not (ROOT / name).is_file()]
    assert not missing, missing
