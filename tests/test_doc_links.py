"""Every relative link and image in the README and the Markdown under docs/ points at a file
that exists (the tuning log moved out of the README; its plots' paths moved with it)."""

import glob
import os
import re

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LINK = re.compile(r"\]\(([^)\s]+)\)")


def _docs():
    return ["README.md"] + sorted(os.path.relpath(p, ROOT) for p in glob.glob(os.path.join(ROOT, "docs", "**", "*.md"),
                                                                            recursive=True))


@pytest.mark.parametrize("doc", _docs())
def test_relative_links_exist(doc):
    text = open(os.path.join(ROOT, doc), encoding="utf-8").read()
    missing = []
    for target in LINK.findall(text):
        if re.match(r"[a-z]+:", target) or target.startswith("#"):
            continue
        path = os.path.normpath(os.path.join(ROOT, os.path.dirname(doc), target.split("#")[0]))
        if not os.path.exists(path):
            missing.append(target)
    assert not missing, f"{doc}: links to files that do not exist: {missing}"
