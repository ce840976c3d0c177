"""The docs run as written, and the generated references match the code.

Every fenced code block of ``README.md``, ``models/README.md`` (and each robot folder's) and
``docs/*.md`` is run (``bash``: line by line, each line's exit status
checked; ``python``: as a script; ``yaml``: parsed, and written to a file
where the doc says so), in order, in one empty folder per document, so a
later block may use the files an earlier one made.  Blocks without a
language are diagrams, ``text`` and ``console`` blocks are shown, not run.

A block that is not run as it stands says so **in the rendered text**: the
paragraph right before its fence is one line in italics, which the reader
sees and this test reads (no HTML comment, no list kept here):

- ``*Not run by the doc test: REASON.*``: not run, with the reason (reported);
- ``*Synopsis (placeholders, not run):*``: before a ``text`` block only (placeholders
  never stand in a ``bash`` block); every ``text`` block of commands has it;
- ``*Saved as `NAME`:*``: the block is the content of ``NAME`` (written, then used by later blocks);
- ``*Needs an OpenGL backend ...*``: run where one renders off-screen, else skipped with the reason;
- ``*Needs the public recordings in `../shared/data/SUB/` ...*``: the data set ``SUB`` (the line names
  its source and licence) is copied into the folder, or the block is skipped with the reason;
- ``*Run from a checkout ...*``: ``tools/``, ``docs/`` and ``models/`` of this checkout are linked in.

Why not a doc-test library: sybil and pytest-markdown-docs mark a skipped
block with an HTML comment or a word in the fence's info string, and
neither shows on a rendered page; neither runs a shell block line by line
against an expected exit status.  The harness here is about 150 lines.

A bash line whose comment says ``exits N`` must exit with status N (and
``exits N: names A, B`` must name A and B on stderr);
every other line must exit 0.  ``pamtwin`` runs this checkout's package and
``python`` is the suite's interpreter (as with the project's venv active).
"""
import dataclasses
import importlib.util
import os
import pathlib
import re
import shutil
import stat
import subprocess
import sys

import pytest
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOC_FILES = [ROOT / "README.md", ROOT / "models" / "README.md", *sorted((ROOT / "models").glob("*/README.md")), *sorted((ROOT / "docs").glob("*.md"))]
SHARED_DATA = ROOT.parent / "shared" / "data"
FENCE = re.compile(r"^```\s*([\w-]*)\s*$")
ITALIC = re.compile(r"^\*(?!\*)(.+?)(?<!\*)\*$")
#: The visible marks: (kind, the italic line's pattern; ``arg``: the reason, file name or data set)
MARK_KINDS = [
    ("skip", re.compile(r"Not run by the doc test: (?P<arg>\S.*?)\.?$")),
    ("synopsis", re.compile(r"Synopsis \([^)]*\bnot run\):?(\s.*)?$")),
    ("file", re.compile(r"Saved as `(?P<arg>[^`/]+)`.*:$")),
    ("gl", re.compile(r"Needs an OpenGL backend\b.*")),
    ("data", re.compile(r"Needs the public recordings? in `\.\./shared/data/(?P<arg>[\w.-]+)/?`.*")),
    ("checkout", re.compile(r"Run from a checkout\b.*")),
]
#: An italic line before a fence that begins so is meant as a mark, and must parse as one.
MARK_WORDS = re.compile(r"^(Not run\b|Synopsis\b|Saved as\b|Needs (an OpenGL|the public)\b|Run from a checkout\b)")
HIDDEN = re.compile(r"<!--\s*doc-test")
EXITS = re.compile(r"#.*\bexits (\d+)\b")
NAMES = re.compile(r"#.*\bexits \d+: names ([\w.\[\]-]+(?:, [\w.\[\]-]+)*)")
CODE = {"bash", "sh", "python", "yaml"}
SHOWN = {"", "text", "console", "json"}
COMMANDS = re.compile(r"^\s*(\$ )?(pamtwin|python3?|pip)\s")

_spec = importlib.util.spec_from_file_location("reference", ROOT / "tools" / "reference.py")
reference = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(reference)


@dataclasses.dataclass
class Block:
    doc: pathlib.Path
    line: int
    lang: str
    text: str
    kind: str = ""          # the mark's kind ('' = none)
    arg: str = ""           # its reason, file name or data set
    mark_text: str = ""     # the italic line as written (or a word that did not parse)

    @property
    def where(self) -> str:
        return f"{self.doc.relative_to(ROOT)}:{self.line}"


def parse_mark(paragraph: str) -> tuple[str, str, str]:
    """(kind, arg, text) of the paragraph before a fence; kind '' when it is no mark, '?' when it reads as one
    but does not parse."""
    m = ITALIC.match(paragraph.strip())
    if not m:
        return "", "", ""
    text = m.group(1).strip()
    for kind, pat in MARK_KINDS:
        mm = pat.match(text)
        if mm:
            return kind, (mm.groupdict().get("arg") or "").strip(), text
    return ("?", "", text) if MARK_WORDS.match(text) else ("", "", "")


def blocks(doc: pathlib.Path) -> list[Block]:
    out, lines = [], doc.read_text().splitlines()
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        j = i + 1
        while j < len(lines) and not lines[j].startswith("```"):
            j += 1
        k = i - 1
        while k >= 0 and not lines[k].strip():
            k -= 1
        para = []                                   # the paragraph before the fence (it may wrap)
        while k >= 0 and lines[k].strip() and not lines[k].startswith("```"):
            para.insert(0, lines[k].strip())
            k -= 1
        kind, arg, text = parse_mark(" ".join(para))
        out.append(Block(doc, i + 1, m.group(1), "\n".join(lines[i + 1:j]) + "\n", kind, arg, text))
        i = j + 1
    return out


def commands(text: str) -> list[str]:
    """The logical lines of a bash block (``\\`` continuations joined), comments and blank lines left out."""
    out, cur = [], ""
    for raw in text.splitlines():
        if raw.rstrip().endswith("\\"):
            cur += raw.rstrip()[:-1] + " "
            continue
        line = (cur + raw).strip()
        cur = ""
        if line and not line.startswith("#"):
            out.append(line)
    return out


def gl_backend() -> str | None:
    from pamtwin.render import BACKENDS, probe_backend
    for b in BACKENDS:
        if probe_backend(b)[0]:
            return b
    return None


def run_doc(doc: pathlib.Path, work: pathlib.Path) -> tuple[list[str], list[str]]:
    """Run the blocks of ``doc`` in ``work``; returns (blocks run, blocks skipped with the reason)."""
    bin_dir = work / ".bin"
    bin_dir.mkdir()
    wrapper = bin_dir / "pamtwin"
    wrapper.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m pamtwin "$@"\n')
    wrapper.chmod(wrapper.stat().st_mode | stat.S_IEXEC)
    (bin_dir / "python").symlink_to(sys.executable)     # the environment's python, as with the venv active
    env = dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}",
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))
    env.setdefault("MUJOCO_GL", "egl")
    ran, skipped = [], []
    gl = "unprobed"
    for b in blocks(doc):
        if b.lang not in CODE:
            continue
        if b.kind == "skip":
            skipped.append(f"{b.where}: {b.arg}")
            continue
        if b.kind == "gl":
            if gl == "unprobed":
                gl = gl_backend()
            if gl is None:
                skipped.append(f"{b.where}: no OpenGL backend can render off-screen here")
                continue
            env["MUJOCO_GL"] = gl
        if b.kind == "data":
            if not (SHARED_DATA / b.arg).is_dir():
                skipped.append(f"{b.where}: needs the public recordings in {SHARED_DATA / b.arg}")
                continue
            for f in (SHARED_DATA / b.arg).iterdir():     # copies: a block may write a file of that name
                if f.is_file() and not (work / f.name).exists():
                    shutil.copyfile(f, work / f.name)
        if b.kind == "checkout":      # run as from a checkout: its tools/, docs/ and models/ are there
            for name in ("tools", "docs", "models"):
                if not (work / name).exists():
                    (work / name).symlink_to(ROOT / name)
        if b.kind == "file":
            (work / b.arg).write_text(b.text)
        if b.lang == "yaml":
            yaml.safe_load(b.text)
        elif b.lang == "python":
            script = work / f".block_{b.line}.py"
            script.write_text(b.text)
            r = subprocess.run([sys.executable, str(script)], cwd=work, env=env, capture_output=True, text=True,
                               timeout=600)
            assert r.returncode == 0, f"{b.where}: the Python block failed:\n{r.stderr[-3000:]}"
        else:
            for cmd in commands(b.text):
                want = int(EXITS.search(cmd).group(1)) if EXITS.search(cmd) else 0
                r = subprocess.run(["bash", "-c", cmd], cwd=work, env=env, capture_output=True, text=True,
                                   timeout=600)
                assert r.returncode == want, (f"{b.where}: `{cmd}` exited {r.returncode} (expected {want}):\n"
                                              f"{(r.stdout + r.stderr)[-3000:]}")
                names = NAMES.search(cmd)
                for name in names.group(1).split(", ") if names else ():
                    assert name in r.stderr, f"{b.where}: `{cmd}`: the message does not name {name}: {r.stderr}"
        ran.append(b.where)
    return ran, skipped


@pytest.mark.parametrize("doc", DOC_FILES, ids=[str(d.relative_to(ROOT)) for d in DOC_FILES])
def test_doc_blocks_run_as_written(doc, tmp_path, record_property):
    ran, skipped = run_doc(doc, tmp_path)
    record_property("ran", ran)
    record_property("skipped", skipped)
    print(f"{doc.relative_to(ROOT)}: {len(ran)} block(s) run, {len(skipped)} skipped")
    for s in skipped:
        print("  skipped " + s)
    for s in skipped:
        assert s.split(": ", 1)[1].strip(), f"{s}: a skip needs its reason"


def test_every_code_block_has_a_known_language_or_is_a_diagram():
    for doc in DOC_FILES:
        for b in blocks(doc):
            assert b.lang in CODE or b.lang in SHOWN, f"{b.where}: language {b.lang!r}"


def test_every_mark_shows_when_rendered_and_parses():
    """No mark hides in an HTML comment; an italic line that reads as a mark is one; a skip gives its reason."""
    for doc in DOC_FILES:
        for n, line in enumerate(doc.read_text().splitlines(), 1):
            assert not HIDDEN.search(line), (
                f"{doc.relative_to(ROOT)}:{n}: a doc-test mark in an HTML comment does not render; write it as a "
                f"visible italic line before the block (tests/test_docs.py's docstring lists them)")
        for b in blocks(doc):
            assert b.kind != "?", f"{b.where}: the line before the block reads as a mark but is none: {b.mark_text!r}"
            if b.kind == "skip":
                assert b.arg, f"{b.where}: a skip needs its reason"
            if b.kind == "synopsis":
                assert b.lang not in CODE, f"{b.where}: a synopsis (placeholders) goes in a text block, not {b.lang}"
            if b.kind == "file":
                assert b.lang in CODE, f"{b.where}: only a code block is saved as a file"


def test_every_block_of_commands_runs_or_is_marked():
    """A text block of commands (``pamtwin ...``, ``python ...``) is a synopsis, marked as one; a bash block is run
    or says why not."""
    for doc in DOC_FILES:
        for b in blocks(doc):
            if b.lang in ("text", "console") and any(COMMANDS.match(x) for x in b.text.splitlines()):
                assert b.kind == "synopsis", (f"{b.where}: a text block of commands: run it (bash) or mark it "
                                              f"*Synopsis (placeholders, not run):*")


def test_marks_are_read_from_the_visible_line(tmp_path):
    def one(md: str) -> Block:
        (tmp_path / "doc.md").write_text(md)
        return blocks(tmp_path / "doc.md")[0]
    b = one("*Not run by the doc test: it takes hours.*\n\n```bash\nx\n```\n")
    assert (b.kind, b.arg) == ("skip", "it takes hours")
    assert one("*Synopsis (placeholders, not run):*\n```text\npamtwin X\n```\n").kind == "synopsis"
    b = one("*Saved as `my.yaml` (the scenario):*\n\n```yaml\na: 1\n```\n")
    assert (b.kind, b.arg) == ("file", "my.yaml")
    b = one("*Needs the public recordings in `../shared/data/pneusim-antagonistic-pam/` (pneu-sim,\nApache-2.0).*\n"
            "```bash\nx\n```\n")
    assert (b.kind, b.arg) == ("data", "pneusim-antagonistic-pam")
    assert one("*Needs an OpenGL backend (the last line renders).*\n```bash\nx\n```\n").kind == "gl"
    assert one("*Run from a checkout (it reads `tools/`).*\n```bash\nx\n```\n").kind == "checkout"
    assert one("*Not run, because.*\n```bash\nx\n```\n").kind == "?"          # a mark gone wrong is caught
    assert one("Some *prose* that ends in a colon:\n```bash\nx\n```\n").kind == ""
    assert one("*Feedforward*: the rate.\n```bash\nx\n```\n").kind == ""


# ---- the generated references ----------------------------------------------------------
def test_reference_and_schemas_are_up_to_date_with_the_code():
    stale = [str(p.relative_to(ROOT)) for p, text in reference.outputs().items()
             if not p.exists() or p.read_text() != text]
    assert not stale, f"out of date with the code: {stale}; run python tools/reference.py"


def bundled_files():
    from pamtwin.resources import data_path
    out = [("scenario", p) for p in sorted(data_path("models", "testbed", "scenarios").glob("*.yaml"))]
    out += [("scenario", p) for p in sorted((ROOT / "docs" / "examples").glob("*.yaml"))
            if "kind" in yaml.safe_load(p.read_text())]     # the example scenarios (not the datasheet)
    out += [("params", ROOT / "models" / "testbed" / "params" / "bench.yaml")]
    out += [("sweep", p) for p in sorted(data_path("campaigns").glob("*.yaml"))]
    return out


@pytest.mark.parametrize("schema, path", bundled_files(), ids=lambda x: getattr(x, "name", x))
def test_schemas_accept_every_bundled_file(schema, path):
    assert reference.validate(yaml.safe_load(path.read_text()), reference.schemas()[schema]) == []


def test_schemas_are_valid_json_schema_and_agree_with_the_validator():
    jsonschema = pytest.importorskip("jsonschema", reason="jsonschema is not installed: the schemas are checked "
                                                          "by tools/reference.py's own validator only")
    for name, sch in reference.schemas().items():
        jsonschema.Draft202012Validator.check_schema(sch)
    for schema, path in bundled_files():
        jsonschema.validate(yaml.safe_load(path.read_text()), reference.schemas()[schema])


BAD = [
    ("scenario", {"controller": {"noise": {"seed": -1}}}, "controller.noise.seed"),
    ("scenario", {"initial": {"angle_deg": 120}}, "initial.angle_deg"),
    ("scenario", {"reference": {"type": "sine", "offset": 0, "amplitude": 5, "period_s": -1}}, "reference.period_s"),
    ("scenario", {"payload": {"changes": [{"t_s": 1.0, "mass_kg": 99}]}}, "payload.changes[0].mass_kg"),
    ("scenario", {"controller": {"typo_key": 1}}, "controller.typo_key"),
    ("params", {"valve": {"model": "magic"}}, "valve.model"),
    ("params", {"arm": {"payload_kg": {"value": 1.0, "unit": "g"}}}, "arm.payload_kg"),
]


def deep_update(d, u):
    for k, v in u.items():
        merge = isinstance(v, dict) and isinstance(d.get(k), dict) and "type" not in v   # a signal replaces
        d[k] = deep_update(dict(d[k]), v) if merge else v
    return d


@pytest.mark.parametrize("schema, change, key", BAD, ids=[b[2] for b in BAD])
def test_an_invalid_file_is_named_by_its_key_path_by_the_schema_and_by_the_loader(schema, change, key, tmp_path):
    from pamtwin.errors import ParameterError, ScenarioError
    from pamtwin.params import params_from_dict
    from pamtwin.run.loop import prepare, scenario_params
    from pamtwin.run.scenario import load_scenario
    from pamtwin.twin.core import Twin
    base = ROOT / "models" / "testbed" / "scenarios" / "square-4bar.yaml" if schema == "scenario" else ROOT / "models" / "testbed" / "params" / "bench.yaml"
    raw = deep_update(yaml.safe_load(base.read_text()), change)
    errs = reference.validate(raw, reference.schemas()[schema])
    assert errs and all(e.startswith(key) for e in errs), errs
    if schema == "params":
        with pytest.raises(ParameterError, match=re.escape(key)):
            params_from_dict(raw)
        return
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(raw))
    with pytest.raises(ScenarioError, match=re.escape(key)):
        sc = load_scenario(f)
        p = scenario_params(sc)
        twin = Twin(p)
        try:
            prepare(sc, twin, p)     # the controller section is built with the driver
        finally:
            twin.close()
