"""What an FMU carries in documentation/ (FMI 2.0, section 2.4): its readme as the entry point
index.html, the readme itself, and its reference result (in.csv, out.csv).

The files are the repository's fmus/<name>/ (an installed package carries a copy, setup.py);
the readme's Markdown is rendered by a converter that knows what those readmes use:
headings, paragraphs, fenced code, pipe tables and inline code.
"""

from __future__ import annotations

import html
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1]
#: a checkout's fmus/<name>/, else the installed package's copy
FOLDERS = (PACKAGE.parent / "fmus", PACKAGE / "fmu" / "readmes")
FILES = ("README.md", "in.csv", "out.csv")


def documentation_folder(name: str) -> Path:
    """The folder of the FMU's readme and reference result; FileNotFoundError naming where
    it was looked for."""
    for folder in FOLDERS:
        if all((folder / name / f).is_file() for f in FILES):
            return folder / name
    looked = ", ".join(str(f / name) for f in FOLDERS)
    raise FileNotFoundError(f"{name}: no {', '.join(FILES)} in {looked}")


def documentation_sources(name: str) -> dict[str, bytes]:
    """What makes the FMU's documentation: its files and this module (which renders the
    page), for the content hash; cheaper than rendering."""
    folder = documentation_folder(name)
    sources = {f"documentation/{f}": (folder / f).read_bytes() for f in FILES}
    return sources | {"documentation renderer": Path(__file__).read_bytes()}


def documentation_files(name: str) -> dict[str, bytes]:
    """documentation/<file> -> bytes: index.html, README.md, in.csv, out.csv."""
    folder = documentation_folder(name)
    files = {f"documentation/{f}": (folder / f).read_bytes() for f in FILES}
    readme = files["documentation/README.md"].decode()
    files["documentation/index.html"] = readme_html(name, readme).encode()
    return files


def readme_html(title: str, markdown: str) -> str:
    """A standalone HTML page of a readme."""
    body = "\n".join(_blocks(markdown.splitlines()))
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(title)}</title>\n</head>\n<body>\n{body}\n</body>\n</html>\n"
    )


def _inline(text: str) -> str:
    """Escaped text with `code` spans."""
    parts = re.split(r"`([^`]*)`", text)
    return "".join(
        f"<code>{html.escape(p)}</code>" if i % 2 else html.escape(p) for i, p in enumerate(parts)
    )


def _cells(line: str) -> list[str]:
    """The cells of a pipe-table row (an escaped pipe \\| stays in its cell)."""
    cells = re.split(r"(?<!\\)\|", line.strip().strip("|"))
    return [c.strip().replace("\\|", "|") for c in cells]


def _blocks(lines: list[str]):
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("```"):
            end = next((j for j in range(i + 1, len(lines)) if lines[j].startswith("```")), None)
            end = len(lines) if end is None else end
            yield "<pre><code>" + html.escape("\n".join(lines[i + 1 : end])) + "</code></pre>"
            i = end + 1
        elif heading := re.match(r"(#{1,6}) (.*)", line):
            level = len(heading.group(1))
            yield f"<h{level}>{_inline(heading.group(2))}</h{level}>"
            i += 1
        elif line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                rows.append(_cells(lines[i]))
                i += 1
            head, body = rows[0], [r for r in rows[1:] if not all(set(c) <= set("-: ") for c in r)]
            yield "<table>\n<tr>" + "".join(f"<th>{_inline(c)}</th>" for c in head) + "</tr>"
            for row in body:
                yield "<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in row) + "</tr>"
            yield "</table>"
        elif line.strip():
            start, i = i, i + 1
            while i < len(lines) and lines[i].strip() and not re.match(r"(```|#|\|)", lines[i]):
                i += 1
            yield "<p>" + _inline(" ".join(lines[start:i])) + "</p>"
        else:
            i += 1
