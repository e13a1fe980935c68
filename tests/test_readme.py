"""The README and docs/ as a newcomer meets them: the quickstart prints what is quoted, and links resolve."""

import re
import runpy
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def test_the_quickstart_prints_what_the_readme_quotes(capsys):
    readme = (ROOT / "README.md").read_text()
    script = (ROOT / "examples" / "quickstart.py").read_text()
    code = script.split('"""', 2)[2].strip()
    assert f"```python\n{code}\n```" in readme  # the README shows the script as it is
    runpy.run_path(str(ROOT / "examples" / "quickstart.py"), run_name="__main__")
    printed = capsys.readouterr().out.strip()
    quoted = readme.split("It prints", 1)[1].split("```text\n", 1)[1].split("```", 1)[0].strip()
    assert printed == quoted


def test_links_resolve_inside_the_repository():
    for page in PAGES:
        text = page.read_text()
        assert "../shared" not in text and "NOTES.md" not in text, page
        for target in re.findall(r"\]\(([^)#\s]+)", text):
            if target.startswith(("http://", "https://")):
                continue
            assert (page.parent / target).exists(), f"{page.relative_to(ROOT)} links to {target}, which is missing"
