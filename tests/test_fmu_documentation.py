"""Each FMU carries documentation/ (FMI 2.0, section 2.4): index.html, its readme and its
reference result, the repository's files; the content hash covers them."""

from __future__ import annotations

import zipfile
from html.parser import HTMLParser

import pytest
from fmi_host import NAMES, ROOT

from pncw_cosim.fmu import build as fmu_build
from pncw_cosim.fmu.build import source_hash
from pncw_cosim.fmu.documentation import readme_html


class _Page(HTMLParser):
    """The tags and text of a page, checking that every tag opened is closed."""

    def __init__(self):
        super().__init__()
        self.open, self.tags, self.text = [], [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        if tag != "meta":  # the one void element of the page
            self.open.append(tag)

    def handle_endtag(self, tag):
        assert self.open.pop() == tag

    def handle_data(self, data):
        self.text.append(data)


def _page(text: str) -> _Page:
    page = _Page()
    page.feed(text)
    page.close()
    assert page.open == []
    return page


@pytest.mark.parametrize("name", NAMES)
def test_an_fmu_carries_its_readme_and_reference_result(fmus, name):
    with zipfile.ZipFile(fmus[name]) as archive:
        files = {n: archive.read(n) for n in archive.namelist() if n.startswith("documentation/")}
    copied = ("README.md", "in.csv", "out.csv")
    assert set(files) == {f"documentation/{f}" for f in ("index.html", *copied)}
    for file in copied:
        assert files[f"documentation/{file}"] == (ROOT / "fmus" / name / file).read_bytes(), file
    page = _page(files["documentation/index.html"].decode())
    assert page.tags[:4] == ["html", "head", "meta", "title"] and "table" in page.tags
    assert f"# {name}" not in "".join(page.text) and name in page.text


def test_the_hash_covers_the_documentation(monkeypatch):
    before = source_hash("ServoValve")
    real = fmu_build.documentation_sources
    for edited in ("documentation/README.md", "documentation/out.csv", "documentation renderer"):

        def sources(name, edited=edited):
            return {k: v + b"\n" if k == edited else v for k, v in real(name).items()}

        monkeypatch.setattr(fmu_build, "documentation_sources", sources)
        assert source_hash("ServoValve") != before, edited


def test_the_readme_page_renders_what_the_readmes_use():
    markdown = "\n".join(
        [
            "# Valve <1>",
            "",
            "A `u` line",
            "and its continuation.",
            "",
            "```python",
            "x = 1 < 2",
            "```",
            "",
            "| name | meaning |",
            "| --- | --- |",
            "| `k_v` | A_v = k_v*\\|u\\| |",
        ]
    )
    page = readme_html("Valve", markdown)
    assert "<h1>Valve &lt;1&gt;</h1>" in page
    assert "<p>A <code>u</code> line and its continuation.</p>" in page
    assert "<pre><code>x = 1 &lt; 2</code></pre>" in page
    assert "<tr><td><code>k_v</code></td><td>A_v = k_v*|u|</td></tr>" in page
    assert page.count("<tr>") == 2  # the header row and one row: no separator row
    _page(page)
