"""Citations of the paper in the source point at equations, sections, tables, lines it has.

The paper's LaTeX source (``../shared/seed/000_0aa1ac0918b06d0a.txt``, skipped when absent) is read
for what it numbers: equations (``equation`` and the numbered ``maxi`` problems of optidef, in
order), sections and subsections, tables, figures with their sub-figures, and the numbered lines
of Algorithm 1 (algorithm2e with ``\\LinesNumbered``: every statement, block header and block
``end`` is a line; a ``\\uIf`` has no ``end``). Every ``eq. N``, ``Sec. X-Y``, ``Table N``,
``Fig. Na`` and ``Algorithm 1 line(s) a-b`` in the code of ``resilience/``, ``planning/`` and
``sim/`` must point inside those ranges, unless the text just before it names another reference
(Krause et al., Rasmussen & Williams, LeBlanc et al., ...). On top of the ranges, a few quantities
are tied to their equation: linear consensus is eq. 5, ``P_r`` eq. 6, mutual information eq. 4,
the squared exponential kernel eq. 3. Sections I and V (introduction and conclusion) implement
nothing, so citing them is refused too (the simulations are Section IV).
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The checkout's neighbour ``shared/`` (CI), or the one above a worktree folder.
PAPER_CANDIDATES = [
    base / "shared" / "seed" / "000_0aa1ac0918b06d0a.txt" for base in (ROOT.parent, ROOT.parents[1])
]
#: The source folders: those of pyproject's ``[tool.setuptools.package-dir]``.
FOLDERS = tuple(tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
                ["tool"]["setuptools"]["package-dir"].values())

#: Wrong citations that are known and awaiting a fix, as (file, citation); listed so that the
#: rest is checked. Remove an entry when it is fixed.
KNOWN_WRONG: set[tuple[str, str]] = set()

#: Text within this many characters before a citation that names another source.
LOOKBACK = 80
OTHER_REFERENCES = re.compile(
    r"krause|r&w|rasmussen|leblanc|saldana|usevitch|thrun|coulter|singh|deisenroth", re.I
)
ROMAN = {"I": 1, "II": 2, "III": 3, "IV": 4, "V": 5, "VI": 6, "VII": 7, "VIII": 8}

EQ = re.compile(r"\beqs?\.?\s*\(?(\d+(?:\.\d+)?)\)?((?:\s*(?:-|and|,|to)\s*\(?\d+\)?)*)", re.I)
SECTION = re.compile(r"\b(sec(?:tion)?\.?\s+|paper\s+)([IVX]+)(?:-([A-Z]))?\b(?![-\w])", re.I)
TABLE = re.compile(r"\b[Tt]ables?\s+([IVX]+|\d+)\b(?!\.\d)(?:\s+and\s+([IVX]+|\d+)\b(?!\.\d))?")
FIGURE = re.compile(r"\bfig(?:ure)?s?\.?\s*(\d+)([a-z])?\b(?!\.\d)", re.I)
ALG_LINES = re.compile(
    r"\balg(?:orithm)?\.?\s*1\b,?\s*(?:lines?|l\.)\s*(\d+)(?:\s*-\s*(\d+))?", re.I
)
#: Quantity named just before an equation citation -> the equation that defines it.
ANCHORS = {
    "linear consensus": 5,
    "P_r": 6,
    "mutual information": 4,
    "squared exponential": 3,
}


class Paper:
    """What the paper numbers, read from its LaTeX source."""

    def __init__(self, tex: str) -> None:
        body = tex.split(r"\begin{document}", 1)[1]
        self.equations = len(re.findall(r"\\begin\{(?:equation|maxi|mini|align|gather)\}", body))
        parts = re.split(r"\\section\{", body)[1:]
        self.sections = {i + 1: part.count(r"\subsection{") for i, part in enumerate(parts)}
        self.tables = len(re.findall(r"\\captionof\{table\}|\\begin\{table\*?\}\s*\\caption", body))
        self.figures = []  # number of sub-figures of figure k + 1
        for fig in re.findall(r"\\begin\{figure\*?\}(.*?)\\end\{figure\*?\}", body, re.S):
            self.figures.append(fig.count(r"\subfloat"))
        alg = re.search(r"\\begin\{algorithm\}(.*?)\\end\{algorithm\}", body, re.S).group(1)
        alg = alg.split(r"\caption", 1)[0]
        statements = alg.count(r"\;") + alg.count("\\\\")
        blocks = re.findall(r"\\(ForAll|ForEach|For|While|uIf|If|Else)\b", alg)
        ends = sum(1 for b in blocks if not b.startswith("u"))
        last = alg.rstrip().rsplit(r"\;", 1)[-1].strip().strip("}").strip()
        self.algorithm_lines = statements + len(blocks) + ends + (1 if last else 0)


@pytest.fixture(scope="module")
def paper() -> Paper:
    found = [p for p in PAPER_CANDIDATES if p.exists()]
    if not found:
        pytest.skip(f"the paper's source is not here ({PAPER_CANDIDATES[0]})")
    return Paper(found[0].read_text(encoding="utf-8"))


def test_paper_numbering_as_read(paper: Paper) -> None:
    # The paper's own cross-check: its text says "Repeat from step 12" for the online loop,
    # whose `if` is line 12 only when every statement, header and `end` is numbered (21 lines).
    assert paper.equations == 10
    assert paper.sections == {1: 0, 2: 3, 3: 4, 4: 0, 5: 0}
    assert paper.tables == 2
    assert paper.figures == [0, 2, 2, 3, 4, 4]
    assert paper.algorithm_lines == 21


def _sources() -> list[Path]:
    return sorted(p for folder in FOLDERS for p in (ROOT / folder).rglob("*.py"))


def _is_other_reference(text: str, start: int) -> bool:
    """True when the text just before ``start`` names another reference and not the paper."""
    line_start = text.rfind("\n", 0, start) + 1
    before = text[max(line_start, start - LOOKBACK) : start]
    hits = list(OTHER_REFERENCES.finditer(before))
    return bool(hits) and "paper" not in before[hits[-1].end() :]


def _numbers(first: str, rest: str) -> list[int]:
    nums = [int(first)] + [int(x) for x in re.findall(r"\d+", rest)]
    if re.search(r"-|to", rest) and len(nums) == 2:
        return list(range(nums[0], nums[1] + 1))
    return nums


def problems_in(text: str, paper: Paper) -> list[tuple[int, str, str]]:
    """(line, citation, why) for every citation of ``text`` the paper does not have."""
    found: list[tuple[int, str, str]] = []

    def add(m: re.Match, why: str) -> None:
        found.append((text.count("\n", 0, m.start()) + 1, m.group(0).strip(), why))

    for m in EQ.finditer(text):
        if "." in m.group(1) or _is_other_reference(text, m.start()):
            continue
        nums = _numbers(m.group(1), m.group(2))
        if any(not 1 <= k <= paper.equations for k in nums):
            add(m, f"the paper has eqs. 1-{paper.equations}")
            continue
        # The quantity must be named in the same clause: after the last ")" or ";" of the line.
        clause = max(text.rfind(c, 0, m.start()) for c in "\n);") + 1
        before = text[max(clause, m.start() - 40) : m.start()]
        for name, eq in ANCHORS.items():
            if name in before and eq not in nums:
                add(m, f"{name} is eq. {eq}")
    for m in SECTION.finditer(text):
        if _is_other_reference(text, m.start()):
            continue
        sec = ROMAN.get(m.group(2).upper())
        sub = m.group(3)
        if sec is None or sec not in paper.sections:
            add(m, f"the paper has sections I-{len(paper.sections)}")
        elif sec in (1, len(paper.sections)):
            add(m, "the introduction and the conclusion implement nothing (simulations: IV)")
        elif sub is not None and not 1 <= ord(sub.upper()) - 64 <= paper.sections[sec]:
            add(m, f"section {m.group(2)} has {paper.sections[sec]} subsections")
    for m in TABLE.finditer(text):
        for g in m.groups():
            if g is None:
                continue
            k = ROMAN.get(g) if not g.isdigit() else int(g)
            if k is None or not 1 <= k <= paper.tables:
                add(m, f"the paper has tables 1-{paper.tables}")
    for m in FIGURE.finditer(text):
        if _is_other_reference(text, m.start()):
            continue
        k, sub = int(m.group(1)), m.group(2)
        if not 1 <= k <= len(paper.figures):
            add(m, f"the paper has figs. 1-{len(paper.figures)}")
        elif sub is not None and not 1 <= ord(sub) - 96 <= paper.figures[k - 1]:
            add(m, f"fig. {k} has {paper.figures[k - 1]} sub-figures")
    for m in ALG_LINES.finditer(text):
        if _is_other_reference(text, m.start()):
            continue
        lines = [int(g) for g in m.groups() if g is not None]
        if any(not 1 <= k <= paper.algorithm_lines for k in lines) or lines != sorted(lines):
            add(m, f"Algorithm 1 has lines 1-{paper.algorithm_lines}")
    return found


def test_checker_finds_wrong_citations(paper: Paper) -> None:
    bad = (
        '"""P_r (paper eq. 5); eqs. 9-11; Sec. IV-B; Section V; Table III; Fig. 7; Fig. 4d;\n'
        "Algorithm 1 lines 1-22; linear consensus (paper eq. 6).\"\"\"\n"
    )
    whys = [why for _, _, why in problems_in(bad, paper)]
    assert len(whys) == 9, whys
    good = (
        '"""P_r (paper eq. 6); eqs. 1-2; eqs. 6 and 9; Sec. III-D; Section IV; Tables I and II;\n'
        "Fig. 4b; Algorithm 1 lines 1-10, l. 15-19; Krause et al. 2008, eq. 5 / Algorithm 1,\n"
        'line 3; R&W eq. 2.30; (LeBlanc et al. 2013; paper Sec. II-C); SE kernel (eq. 3)."""\n'
    )
    assert problems_in(good, paper) == []


def test_citations_exist_in_the_paper(paper: Paper) -> None:
    problems = []
    for path in _sources():
        rel = path.relative_to(ROOT).as_posix()
        for line, cite, why in problems_in(path.read_text(encoding="utf-8"), paper):
            if any(k[0] == rel and k[1] in cite for k in KNOWN_WRONG):
                continue
            problems.append(f"{rel}:{line}: {cite!r}: {why}")
    assert not problems, "\n".join(problems)
