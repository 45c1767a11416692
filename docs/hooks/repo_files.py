"""MkDocs hook: a docs page links a committed file of the repository by its path relative to the page, as it
does on GitHub (``[summary.json](../results/shipped/summary.json)``, ``![...](../results/shipped/aggregate.png)``),
and the built site carries a copy of that file under ``repo/``, so the link works in both places.

A link that leaves ``docs/`` and names no file of the repository (a typo, a moved result, a folder) is a warning,
which ``mkdocs build --strict`` turns into a failed build: a result file the docs cite cannot vanish silently.
"""

from __future__ import annotations

import logging
import posixpath
import re
from pathlib import Path

from mkdocs.structure.files import File, Files

log = logging.getLogger("mkdocs.hooks.repo_files")

# a Markdown link or image whose target starts with ../ (optionally with an #anchor); not inside `code`
LINK = re.compile(r"(?<!`)(!?\[[^\]]*\]\()((?:\.\./)+[^)\s#]+)(#[^)\s]*)?\)")
FENCE = re.compile(r"^(```|~~~)")
PREFIX = "repo"


class RepoFile(File):
    """A repository file copied into the site as it is (a ``.md`` result file is not rendered as a page)."""

    def is_documentation_page(self) -> bool:
        return False


def _outside_links(text: str):
    """(match) for every link that leaves its page's folder upwards, outside fenced code blocks."""
    fenced = False
    for line in text.splitlines():
        if FENCE.match(line.strip()):
            fenced = not fenced
            continue
        if not fenced:
            yield from LINK.finditer(line)


def _target(docs_dir: Path, page_uri: str, link: str) -> tuple[str | None, str]:
    """(the linked file's path relative to the repository root, or None when it is not one; the reason, "" for a
    link that stays inside docs/, which MkDocs itself checks)."""
    root = docs_dir.parent.resolve()
    path = (docs_dir / posixpath.dirname(page_uri) / link).resolve()
    if path.is_relative_to(docs_dir.resolve()):
        return None, ""
    try:
        rel = path.relative_to(root)
    except ValueError:
        return None, "outside the repository"
    if not path.is_file():
        return None, "not a file of the repository" + (" (a folder: link one of its files)" if path.is_dir() else "")
    return rel.as_posix(), ""


def on_files(files: Files, config) -> Files:
    docs_dir = Path(config["docs_dir"])
    wanted: set[str] = set()
    for page in files.documentation_pages():
        for m in _outside_links(Path(page.abs_src_path).read_text(encoding="utf-8")):
            rel, _ = _target(docs_dir, page.src_uri, m.group(2))
            if rel:
                wanted.add(rel)
    root = docs_dir.parent
    for rel in sorted(wanted):
        files.append(RepoFile.generated(config, f"{PREFIX}/{rel}", content=(root / rel).read_bytes()))
    return files


def on_page_markdown(markdown: str, page, config, files) -> str:
    docs_dir = Path(config["docs_dir"])
    here = posixpath.dirname(page.file.src_uri)
    out, fenced = [], False
    for line in markdown.split("\n"):
        if FENCE.match(line.strip()):
            fenced = not fenced
        if not fenced:
            def swap(m: re.Match) -> str:
                rel, why = _target(docs_dir, page.file.src_uri, m.group(2))
                if rel is None:
                    if why:
                        log.warning("%s links '%s', %s", page.file.src_uri, m.group(2), why)
                    return m.group(0)
                return f"{m.group(1)}{posixpath.relpath(f'{PREFIX}/{rel}', here or '.')}{m.group(3) or ''})"

            line = LINK.sub(swap, line)
        out.append(line)
    return "\n".join(out)
