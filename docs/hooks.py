"""MkDocs hook: files outside docs/ that the pages link to become part of the site.

The pages link to the project's own files as they lie in the repository
(`../reports/table1.png`, `../data/raw/README.md`, `../benchmarks/ablation_hulls.py`), so
the links work on GitHub too. MkDocs resolves such a link to the source path
`../reports/table1.png` and, in strict mode, fails because no file of the docs folder has
it. `on_files` reads every page, and every outside Markdown file it adds, for relative
links that leave docs/, and adds each linked file that exists under that very source path
(so the link resolves), written to the site at its path in the repository
(`reports/table1.png`). Outside Markdown files are rendered as pages that are not in the
nav. A link to a file that does not exist is left alone, for strict mode to report.
Nothing is copied into docs/.
"""

from __future__ import annotations

import posixpath
import re
from pathlib import Path

from mkdocs.structure.files import File, Files, InclusionLevel

# [text](target) and ![alt](target): the target up to a space, ')' or '#'
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>#]+)")
FENCE = re.compile(r"^(```|~~~).*?^\1", re.MULTILINE | re.DOTALL)


def _link_targets(markdown: str) -> list[str]:
    """Relative link targets of a Markdown text, code blocks left out."""
    text = FENCE.sub("", markdown)
    return [t for t in LINK.findall(text) if not re.match(r"^[a-z][a-z0-9+.-]*:|^/", t)]


def on_files(files: Files, config) -> Files:
    docs_dir = Path(config.docs_dir).resolve()
    root = docs_dir.parent
    taken = {f.dest_uri for f in files}
    pending = [f for f in files if f.src_uri.endswith(".md")]
    while pending:
        page = pending.pop()
        for target in _link_targets(page.content_string):
            src_uri = posixpath.normpath(posixpath.join(posixpath.dirname(page.src_uri), target))
            if not src_uri.startswith("../") or files.get_file_from_path(src_uri) is not None:
                continue
            path = (docs_dir / src_uri).resolve()
            if not path.is_file() or root not in path.parents:
                continue  # missing, or outside the project: strict mode reports the link
            repo_path = path.relative_to(root).as_posix()
            # the site path a file at repo_path inside docs/ would get (foo.md -> foo/index.html)
            dest_uri = File(repo_path, None, config.site_dir, config.use_directory_urls).dest_uri
            if dest_uri in taken:
                raise ValueError(
                    f"{page.src_uri}: the link to {target} would be written to the site as "
                    f"{dest_uri}, which another file already is"
                )
            taken.add(dest_uri)
            added = File(
                src_uri,
                config.docs_dir,
                config.site_dir,
                config.use_directory_urls,
                dest_uri=dest_uri,
                inclusion=InclusionLevel.NOT_IN_NAV,
            )
            files.append(added)
            if src_uri.endswith(".md"):
                pending.append(added)
    return files
