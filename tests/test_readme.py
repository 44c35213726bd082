"""Every shell and Python block of the READMEs runs as written and prints what the README says it prints.

The blocks are the fenced ones (```` ``` ````) of README.md and fmu_src/*/README.md.  Each runs in a fresh
folder standing in for a clone after the quick start: a copy of the project's files, ``.venv`` this test's
Python environment (a link to it), the copy importable as ``pip install -e .`` would make it (PYTHONPATH).  Shell
blocks run in bash after ``. .venv/bin/activate`` (the README says to activate the venv once), Python
blocks with ``.venv/bin/python``.  An HTML comment right before a block (blank lines between are allowed)
says how the block is checked, several separated by ";":

* ``<!-- readme-test: output -->``: the block is what the runnable block before it prints (stdout and
  stderr, as a terminal shows them); ``...`` stands for any text within a line;
* ``<!-- readme-test: output of `COMMAND` -->``: the block is what the shell command COMMAND prints;
* ``<!-- readme-test: same output as `COMMAND` -->`` (before a runnable block): it prints what COMMAND prints;
* ``<!-- readme-test: checked by tests/FILE.py::TEST -->``: not run here (long-running); TEST must exist;
* ``<!-- readme-test: not run: REASON -->``: a synopsis, or a command this environment stands in for;
* every block that runs must exit with status 0: a crash at exit fails it;
* a block leaves no file behind that git would show as untracked (what it writes goes where .gitignore keeps it
  out of git, e.g. results/).

A block whose lines start with ``$ `` is a transcript: the commands after ``$ `` and then what they print.
Any other block without a marker must be a shell block (no language, ``sh``, ``bash``, ``console``) or a
``python`` block: an unmarked block in another language fails, so that every block is decided on.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "fmu_src").glob("*/README.md"))]
SHELL = ("", "sh", "bash", "shell", "console")
MARKER = re.compile(r"<!--\s*readme-test:(.*?)-->", re.DOTALL)
TIMEOUT = 600


@dataclass
class Block:
    document: Path
    line: int  # of the opening fence, 1-based
    language: str
    text: str
    markers: list[str] = field(default_factory=list)
    output: Block | None = None  # the output block that follows it

    @property
    def name(self) -> str:
        return f"{self.document.relative_to(ROOT)}:{self.line}"

    def marker(self, prefix: str) -> str | None:
        return next((m[len(prefix):].strip() for m in self.markers if m.startswith(prefix)), None)


def read_blocks(document: Path) -> list[Block]:
    """The fenced blocks of ``document``, each with the readme-test markers right before it."""
    lines = document.read_text(encoding="utf-8").splitlines()
    blocks, pending, comment, i = [], [], None, 0
    while i < len(lines):
        line = lines[i]
        if comment is not None or line.lstrip().startswith("<!--"):
            comment = line if comment is None else comment + "\n" + line
            if "-->" in line:
                for found in MARKER.findall(comment):
                    pending += [part.strip() for part in found.split(";") if part.strip()]
                comment = None
        elif line.startswith("```"):
            fence, language = line[:len(line) - len(line.lstrip("`"))], line.strip("`").strip()
            end = next((j for j in range(i + 1, len(lines)) if lines[j].startswith(fence)), None)
            if end is None:
                raise AssertionError(f"{document}:{i + 1}: the block is never closed")
            blocks.append(Block(document, i + 1, language, "\n".join(lines[i + 1:end]), pending))
            pending, i = [], end
        elif line.strip():
            pending = []  # a marker applies to the very next block only
        i += 1
    for previous, block in zip(blocks, blocks[1:]):
        if "output" in block.markers:
            previous.output = block
    return blocks


BLOCKS = [block for document in DOCUMENTS for block in read_blocks(document)]


def is_output(block: Block) -> bool:
    return "output" in block.markers or block.marker("output of") is not None


def matches(expected: str, printed: str) -> bool:
    """Line by line, trailing blanks ignored, ``...`` matching any text within a line."""
    def lines(text):
        return [line.rstrip() for line in text.strip("\n").splitlines()]

    want, got = lines(expected), lines(printed)
    return len(want) == len(got) and all(
        re.fullmatch(".*?".join(re.escape(part) for part in w.split("...")), g) for w, g in zip(want, got))


# what a clone does not have: git's own files, and what .gitignore keeps out of it
NOT_IN_A_CLONE = shutil.ignore_patterns(".git", ".venv", "__pycache__", "*.pyc", ".pytest_cache", ".ruff_cache",
                                        ".hypothesis", "*.egg-info", "build", "results", "figures")


@pytest.fixture
def clone(tmp_path) -> Path:
    """A folder like a fresh clone after the quick start: the project's files and .venv (and a git repository, so
    that what a block leaves behind can be told from what .gitignore keeps out)."""
    shutil.copytree(ROOT, tmp_path / "clone", ignore=NOT_IN_A_CLONE)
    (tmp_path / "clone" / ".venv").symlink_to(Path(sys.prefix), target_is_directory=True)
    subprocess.run(["git", "init", "-q"], cwd=tmp_path / "clone", check=True)
    return tmp_path / "clone"


def untracked(clone: Path) -> set[str]:
    """The files git shows as untracked (not ignored) in the clone."""
    done = subprocess.run(["git", "status", "--porcelain", "--untracked-files=all"], cwd=clone, check=True,
                          capture_output=True, text=True)
    return {line[3:] for line in done.stdout.splitlines() if line.startswith("?? ")}


def environment(clone: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONHOME", "LD_PRELOAD")}
    env["PYTHONPATH"] = str(clone)  # what `pip install -e .` in the clone gives
    env["MPLBACKEND"] = "Agg"
    return env


def run_shell(commands: str, cwd: Path) -> subprocess.CompletedProcess:
    script = f". .venv/bin/activate\nset -e\n{commands}\n"
    return subprocess.run(["bash", "-c", script], cwd=cwd, env=environment(cwd), stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True, timeout=TIMEOUT)


def run_block(block: Block, cwd: Path) -> tuple[subprocess.CompletedProcess, str | None]:
    """Run a block; returns the process and the output the README says it prints (or None)."""
    if block.language == "python":
        script = cwd / "readme_block.py"
        script.write_text(block.text + "\n")
        done = subprocess.run([str(cwd / ".venv" / "bin" / "python"), script.name], cwd=cwd, env=environment(cwd),
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=TIMEOUT)
        return done, block.output.text if block.output else None
    lines = block.text.splitlines()
    if lines and lines[0].startswith("$ "):
        commands = [line[2:] for line in lines if line.startswith("$ ")]
        expected = "\n".join(line for line in lines if not line.startswith("$ "))
        return run_shell("\n".join(commands), cwd), expected
    return run_shell(block.text, cwd), block.output.text if block.output else None


@pytest.mark.parametrize("block", BLOCKS, ids=lambda block: block.name)
def test_readme_block(block: Block, clone: Path):
    checked_by = block.marker("checked by")
    if checked_by is not None:
        path, _, test = checked_by.partition("::")
        source = ROOT / path
        assert source.is_file() and re.search(rf"^def {re.escape(test)}\(", source.read_text(), re.MULTILINE), (
            f"{block.name} says it is checked by {checked_by}, which does not exist")
        return
    if any(m.startswith("not run") for m in block.markers):
        return
    command = block.marker("output of")
    if command is not None:
        done = run_shell(command.strip("`"), clone)
        assert done.returncode == 0, f"{command} (for {block.name}) failed:\n{done.stdout}"
        assert matches(block.text, done.stdout), f"{block.name}: {command} prints\n{done.stdout}"
        return
    if is_output(block):
        return  # checked with the block it belongs to
    assert block.language in (*SHELL, "python"), (
        f"{block.name}: a {block.language!r} block needs a readme-test marker (see tests/test_readme.py)")
    if "ecos" in block.text:  # ecos needs a system library: skipped with what to install, a failure in CI
        from test_interop import require_ecos

        require_ecos()
    before = untracked(clone)
    done, expected = run_block(block, clone)
    # every block exits cleanly: a crash at exit (PythonFMU's, README Known limits) is a failure
    assert done.returncode == 0, (
        f"{block.name} failed (exit status {done.returncode}):\n{block.text}\n---\n{done.stdout}")
    left = sorted(untracked(clone) - before - {"readme_block.py"})
    assert not left, f"{block.name} leaves files behind that git would show as untracked: {left}"
    if expected is not None:
        assert matches(expected, done.stdout), f"{block.name} prints\n{done.stdout}\nbut the README says\n{expected}"
    same_as = block.marker("same output as")
    if same_as is not None:
        other = run_shell(same_as.strip("`"), clone)
        assert other.returncode == 0 and done.stdout == other.stdout, (
            f"{block.name} prints\n{done.stdout}\nbut {same_as} prints\n{other.stdout}")


def test_markers_are_understood():
    known = ("output", "output of", "same output as", "checked by", "not run")
    for block in BLOCKS:
        for marker in block.markers:
            assert marker.startswith(known), f"{block.name}: unknown readme-test marker {marker!r}; known: {known}"
        if "output" in block.markers:
            previous = [b for b in BLOCKS if b.document == block.document and b.line < block.line]
            assert previous and previous[-1].output is block and not is_output(previous[-1]), (
                f"{block.name} is marked output but follows no runnable block")


def test_matching():
    assert matches("a 1.2...\nb", "a 1.23 x\nb\n")
    assert not matches("a 1.2...", "a 1.3")
    assert not matches("a\nb", "a")
