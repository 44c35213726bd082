"""What the install gives: every tool a test skips without is pinned in the ``test`` extra, so that the README's
test command runs every test on a fresh machine (main skipped two pandas tests there: pandas was in no extra)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def test_every_module_a_test_skips_without_is_pinned_in_the_test_extra():
    # the test extra's list in pyproject.toml (tomllib is Python 3.11+; the project runs on 3.10)
    extra = re.search(r"^test = \[(.*?)^\]", (ROOT / "pyproject.toml").read_text(), re.MULTILINE | re.DOTALL)
    pins = {}
    for requirement in re.findall(r'^\s*"([^"]+)"', extra.group(1), re.MULTILINE):
        name, _, rest = requirement.partition("==")
        pins[name.strip().lower()] = rest.split(";")[0].strip()
    needed = set()
    for test in ROOT.glob("tests/**/*.py"):
        needed |= set(re.findall(r"importorskip\(\"([A-Za-z0-9_]+)\"", test.read_text()))
    assert needed >= {"pandas"}
    for module in sorted(needed):
        assert pins.get(module.lower()), f"tests skip without {module}, which the test extra does not pin (==)"
