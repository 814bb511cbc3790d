"""The README's and docs' local links and images point at files in the repository."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ["README.md", "docs/scaling.md", "models/sdf/README.md"]


@pytest.mark.parametrize("doc", DOCS)
def test_local_links_resolve(doc):
    """Every relative link or image target ](path) exists beside the document."""
    path = ROOT / doc
    text = path.read_text()
    targets = re.findall(r"\]\(([^)#\s]+)[^)]*\)", text)
    local = [t for t in targets if "://" not in t and not t.startswith("mailto:")]
    missing = [t for t in local if not (path.parent / t).exists()]
    assert not missing, f"{doc}: missing {missing}"


def test_readme_shows_the_committed_results():
    """The figures, report and summaries the README cites are in docs/results/."""
    for name in ("fig3a.png", "fig3b.png", "fig4a.png", "fig4b.png", "compare.png",
                 "report.md", "summary.json", "trials.csv", "scenario.yaml", "bench.json",
                 "seed1_summary.json"):
        assert (ROOT / "docs" / "results" / name).is_file(), name
